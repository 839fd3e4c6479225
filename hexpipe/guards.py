"""Guards for long-running commands: wall-clock limits, SIGINT / SIGTERM, unstable physics.

`command_guard()` wraps every CLI command (see `cli.user_errors`):
- SIGINT and SIGTERM raise `Interrupted` in the main thread (a KeyboardInterrupt, so code that
  saves a checkpoint on Ctrl-C does so for SIGTERM too); the CLI exits 130 (SIGINT) / 143.
- A watchdog thread sees every signal the moment it arrives (`signal.set_wakeup_fd`, written by
  the C-level handler even while the main thread sits in a long C call). If the command is still
  alive `grace_s` after the first signal (1 s after a second one) it ends the process with the
  same exit code: Ctrl-C always works, and Ctrl-C twice never exits 0.
- `set_wall_limit(seconds, what)`: a command derives a wall-clock budget from its inputs; past
  it, SIGALRM raises `SafetyStop` (exit 3) in the main thread, and the watchdog ends the process
  if that does not unwind within a few seconds.

`check_physics(model, data, where)` raises `SafetyStop` when a MuJoCo simulation went unstable
(non-finite state, or MuJoCo's "Nan, Inf or huge value in QACC" warning counter, after which
MuJoCo silently resets the state and the run would go on with nonsense). No mujoco import here:
the caller passes its model/data.
"""

from __future__ import annotations

import math
import os
import select
import signal
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

from hexpipe.errors import EXIT_SAFETY_STOP, EXIT_SIGINT, EXIT_SIGTERM, SafetyStop

DEFAULT_GRACE_S = 1.0  # after a first signal, how long cleanup may take before a hard exit
SECOND_SIGNAL_GRACE_S = 1.0
HARD_TIMEOUT_MARGIN_S = 5.0  # past the wall limit, how long the SIGALRM unwind may take


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived; `exit_code` is 130 or 143."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum

    @property
    def exit_code(self) -> int:
        return EXIT_SIGTERM if self.signum == signal.SIGTERM else EXIT_SIGINT


def exit_code_for_signal(signum: int) -> int:
    return EXIT_SIGTERM if signum == signal.SIGTERM else EXIT_SIGINT


class _Watchdog:
    """One per guarded command: counts signals and enforces the hard limits."""

    def __init__(self) -> None:
        self.grace_s = DEFAULT_GRACE_S
        self.signals: list[tuple[float, int]] = []  # (monotonic time, signum)
        self.wall_deadline: float | None = None
        self.wall_what = ""
        self.done = threading.Event()
        self.read_fd, self.write_fd = os.pipe()
        os.set_blocking(self.read_fd, False)
        os.set_blocking(self.write_fd, False)
        self.thread = threading.Thread(target=self._run, name="hexpipe-watchdog", daemon=True)

    def _hard_exit(self, code: int, message: str) -> None:
        try:
            sys.stderr.write(f"error: {message}\n")
            sys.stderr.flush()
        finally:
            os._exit(code)

    def _run(self) -> None:
        while not self.done.is_set():
            try:
                ready, _, _ = select.select([self.read_fd], [], [], 0.1)
            except (OSError, ValueError):
                return
            if ready:
                try:
                    data = os.read(self.read_fd, 64)
                except (BlockingIOError, OSError):
                    data = b""
                now = time.monotonic()
                self.signals.extend((now, b) for b in data if b in (signal.SIGINT,
                                                                    signal.SIGTERM))
            if self.done.is_set():
                return
            now = time.monotonic()
            if self.signals:
                t_first, signum = self.signals[0]
                code = exit_code_for_signal(signum)
                if len(self.signals) >= 2 and now - self.signals[1][0] > SECOND_SIGNAL_GRACE_S:
                    self._hard_exit(code, "interrupted twice; exiting now")
                if now - t_first > self.grace_s:
                    self._hard_exit(code, f"{signal.Signals(signum).name}: cleanup took longer "
                                          f"than {self.grace_s:g} s; exiting now")
            if self.wall_deadline is not None and now > self.wall_deadline + HARD_TIMEOUT_MARGIN_S:
                self._hard_exit(EXIT_SAFETY_STOP, f"wall-clock guard: {self.wall_what}; "
                                                  "exiting now")


_current: _Watchdog | None = None


_raised = False


def _on_signal(signum, _frame) -> None:
    """First signal: unwind with Interrupted. Later ones: the watchdog ends the process in 1 s
    (raising again would interrupt the cleanup the first one started)."""
    global _raised
    if not _raised:
        _raised = True
        raise Interrupted(signum)


def _on_alarm(_signum, _frame) -> None:
    wd = _current
    what = wd.wall_what if wd is not None else "the command ran past its wall-clock limit"
    raise SafetyStop(f"wall-clock guard: {what}; give a shorter run or check the inputs")


@contextmanager
def command_guard() -> Iterator[None]:
    """Install the signal handlers, the wakeup fd and the watchdog for one command."""
    global _current
    if threading.current_thread() is not threading.main_thread() or _current is not None:
        yield  # signals can only be handled in the main thread; nested guards share one
        return
    global _raised
    _raised = False
    wd = _Watchdog()
    old_handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM,
                                                     signal.SIGALRM)}
    old_timer, t_enter = signal.getitimer(signal.ITIMER_REAL), time.monotonic()  # pytest-timeout
    old_fd = signal.set_wakeup_fd(wd.write_fd, warn_on_full_buffer=False)
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, _on_signal)
    signal.signal(signal.SIGALRM, _on_alarm)
    _current = wd
    wd.thread.start()
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        wd.done.set()
        signal.set_wakeup_fd(old_fd)
        for s, h in old_handlers.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)
        if old_timer[0] > 0:  # someone else's alarm (a test timeout): give it back
            left = old_timer[0] - (time.monotonic() - t_enter)
            signal.setitimer(signal.ITIMER_REAL, max(left, 0.001), old_timer[1])
        _current = None
        wd.thread.join(timeout=1.0)
        for fd in (wd.read_fd, wd.write_fd):
            os.close(fd)


def set_wall_limit(seconds: float | None, what: str) -> None:
    """Give the running command a wall-clock budget (None: no limit). `what` completes the
    sentence "wall-clock guard: ..." (say what ran and what the limit was derived from)."""
    wd = _current
    if wd is None or threading.current_thread() is not threading.main_thread():
        return
    if seconds is None or not math.isfinite(seconds):
        signal.setitimer(signal.ITIMER_REAL, 0)
        wd.wall_deadline = None
        return
    seconds = max(float(seconds), 0.01)
    wd.wall_what = what
    wd.wall_deadline = time.monotonic() + seconds
    signal.setitimer(signal.ITIMER_REAL, seconds)


@contextmanager
def wall_limit(seconds: float, what: str) -> Iterator[None]:
    """`set_wall_limit` for one block (a stage inside a bigger command: `demo` runs `run`,
    `compare --closed-loop` runs the loop); an outer, tighter limit stays in force, and the
    outer limit comes back when the block ends."""
    wd = _current
    if wd is None or threading.current_thread() is not threading.main_thread():
        yield
        return
    prev_deadline, prev_what = wd.wall_deadline, wd.wall_what
    if prev_deadline is not None and prev_deadline <= time.monotonic() + seconds:
        yield
        return
    set_wall_limit(seconds, what)
    try:
        yield
    finally:
        if prev_deadline is None:
            set_wall_limit(None, "")
        else:
            set_wall_limit(max(prev_deadline - time.monotonic(), 0.01), prev_what)


def set_signal_grace(seconds: float) -> None:
    """How long the command may take to clean up after a first SIGINT / SIGTERM (e.g. the
    robot's stand-down, or a training checkpoint) before the watchdog ends it."""
    if _current is not None:
        _current.grace_s = float(seconds)


# ---- unstable physics ---------------------------------------------------------------------------
def physics_unstable(model, data) -> str | None:
    """Why a MuJoCo simulation is no longer trustworthy, or None if it is fine."""
    import numpy as np

    warning = getattr(data, "warning", None)
    if warning is not None:
        import mujoco

        w = mujoco.mjtWarning
        for kind, field in ((w.mjWARN_BADQACC, "QACC"), (w.mjWARN_BADQVEL, "QVEL"),
                            (w.mjWARN_BADQPOS, "QPOS"), (w.mjWARN_BADCTRL, "CTRL")):
            if warning[kind].number > 0:
                return (last_mujoco_warning()
                        or f"MuJoCo reported NaN, Inf or huge values in {field}")
    for name in ("qpos", "qvel", "qacc"):
        values = getattr(data, name, None)
        if values is not None and not np.isfinite(values).all():
            return f"the state ({name}) holds NaN or Inf"
    return None


def check_physics(model, data, where: str) -> None:
    """Raise SafetyStop (one line) when the simulation went unstable."""
    reason = physics_unstable(model, data)
    if reason is not None:
        t = float(getattr(data, "time", float("nan")))
        raise SafetyStop(f"{where}: the simulation went unstable at t = {t:.3f} s ({reason}); "
                         "check the physical parameters (friction, masses, gains, latencies)")


_mujoco_warnings: list[str] = []


def route_mujoco_warnings() -> None:
    """Keep MuJoCo's warnings (e.g. "Nan, Inf or huge value in QACC") out of the console and
    out of MUJOCO_LOG.TXT in the working directory: `check_physics` reports them in one line."""
    import mujoco

    def keep(text: str) -> None:
        _mujoco_warnings.append(str(text).strip())
        del _mujoco_warnings[:-10]

    mujoco.set_mju_user_warning(keep)


def last_mujoco_warning() -> str | None:
    return _mujoco_warnings[-1] if _mujoco_warnings else None
