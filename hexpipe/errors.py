"""User-facing errors: the CLI prints them as one line (what is wrong and what to do).

Each class carries the exit code the CLI returns for it (README, "Exit codes"):
0 ok, 2 bad input, 3 safety stop, 4 damaged data, 130 interrupted (SIGINT), 143 SIGTERM.
"""

EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_SAFETY_STOP = 3
EXIT_DAMAGED_DATA = 4
EXIT_SIGINT = 130
EXIT_SIGTERM = 143


class HexpipeError(Exception):
    """An error a user can fix; its message is a sentence that says what to do."""

    exit_code = EXIT_BAD_INPUT


class SafetyStop(HexpipeError):
    """A run was stopped to protect the robot, the sim or the machine: a safety trip, an
    unstable simulation (NaN state, MuJoCo QACC warning) or a wall-clock guard."""

    exit_code = EXIT_SAFETY_STOP


class DamagedData(HexpipeError):
    """An input file is damaged (a corrupt MCAP chunk, a truncated file)."""

    exit_code = EXIT_DAMAGED_DATA


class UserInterrupted(HexpipeError):
    """SIGINT / SIGTERM ended the command after it saved what it could (exit 130)."""

    exit_code = EXIT_SIGINT
