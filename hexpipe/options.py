"""The documented range of every numeric command-line option (one table, checked at the CLI).

`check(command, values)` refuses NaN / inf and out-of-range values with one line that names the
option, the value and the allowed range (via `hexpipe.config.check_bounds`, the same check the
typed configs use). `tests/test_fuzz_cli.py` asserts that every int / float option of every
command has an entry here, and README "Option ranges" is `markdown_table()`.
"""

from __future__ import annotations

from typing import Any

from hexpipe.config import check_bounds, describe_bounds
from hexpipe.errors import HexpipeError

SEED = {"ge": 0, "le": 2**32 - 1}  # numpy / SB3 seeds
SEED_HELP = "0 .. 2^32-1"
MAX_CPG_STEPS = 2_000_000  # --seconds / --cpg-dt: keeps the CSV and the arrays in memory bounds

RANGES: dict[str, dict[str, dict[str, float]]] = {
    "build-terrain": {"--seed": SEED, "--difficulty": {"ge": 0, "le": 10},
                      "--segment-m": {"ge": 0.5, "le": 50}, "--transition-m": {"ge": 0, "le": 5}},
    "cpg": {"--seconds": {"gt": 0, "le": 3600}, "--at": {"ge": 0, "le": 3600},
            "--rate": {"gt": 0, "le": 600}, "--cpg-dt": {"ge": 1e-4, "le": 0.1},
            "--sigma": {"gt": 0, "le": 1000}, "--lambda": {"ge": 0, "le": 1000},
            "--kappa": {"gt": 0, "le": 1000}, "--seed": SEED},
    "randomize": {"--n": {"ge": 1, "le": 100_000}, "--seed": SEED},
    "eval": {"--episodes": {"ge": 1, "le": 1000}, "--seed": SEED,
             "--episode-s": {"gt": 0, "le": 3600}, "--hysteresis": {"ge": 1, "le": 500},
             "--video-episodes": {"ge": 1, "le": 1000}},
    "train-classifier": {"--episodes": {"ge": 1, "le": 2000}, "--heldout": {"ge": 1, "le": 2000},
                         "--nominal": {"ge": 0, "le": 2000}, "--seed": {"ge": 0, "lt": 2**31},
                         "--episode-s": {"ge": 2, "le": 600}, "--window": {"ge": 4, "le": 500},
                         "--epochs": {"ge": 1, "le": 1000}, "--width": {"ge": 4, "le": 512},
                         "--torch-threads": {"ge": 1, "le": 64},
                         "--dropout": {"ge": 0, "lt": 1},
                         "--course-episodes": {"ge": 0, "le": 1000},
                         "--course-train-episodes": {"ge": 0, "le": 1000},
                         "--course-episode-s": {"ge": 0, "le": 3600},
                         "--splice-min-new-frac": {"gt": 0, "lt": 1},
                         "--hysteresis": {"ge": 0, "le": 500},
                         "--stem-stride": {"ge": 1, "le": 4}},
    "train": {"--steps": {"ge": 1, "le": 1_000_000_000}, "--seed": SEED},
    "plot-training": {"--smooth": {"ge": 1, "le": 100_000}},
    "export": {"--n-obs": {"ge": 1000, "le": 1_000_000}, "--seed": SEED},
    "run": {"--duration": {"gt": 0, "le": 7 * 86400}, "--rate": {"ge": 1, "le": 1000},
            "--seed": SEED, "--i2c-bus": {"ge": 0, "le": 255},
            "--max-tilt-deg": {"gt": 0, "le": 90}, "--rt-priority": {"ge": 1, "le": 99},
            "--hysteresis": {"ge": 1, "le": 500},
            "--amplitude-rad": {"gt": 0, "le": 0.5}, "--seconds": {"ge": 2, "le": 600}},
    "compare": {"--seed": SEED, "--grid-hz": {"gt": 0, "le": 10_000},
                "--max-lag-s": {"ge": 0, "le": 60}, "--v-tar": {"gt": 0, "le": 10},
                "--move-time-s": {"ge": 0, "le": 10}, "--imu-offset-s": {"ge": -60, "le": 60},
                "--video-s": {"gt": 0, "le": 86400}},
    "demo": {"--seconds": {"gt": 0, "le": 3600}},
    "deploy": {"--port": {"ge": 1, "le": 65535}, "--bwlimit": {"ge": 1, "le": 10_000_000}},
    "logs pull": {"--port": {"ge": 1, "le": 65535}, "--settle-s": {"ge": 0, "le": 86400}},
}

CHOICES: dict[str, dict[str, tuple[str, ...]]] = {
    "plot-training": {"--source": ("auto", "eval", "train")},
}


def check(command: str, values: dict[str, Any]) -> None:
    """Raise HexpipeError (one line) for the first value outside its documented range."""
    table = RANGES.get(command, {})
    for option, value in values.items():
        if value is None:
            continue
        choices = CHOICES.get(command, {}).get(option)
        if choices is not None:
            if value not in choices:
                raise HexpipeError(f"{option} = {value!r} is not allowed; use one of "
                                   f"{', '.join(choices)}")
            continue
        bounds = table.get(option)
        if bounds is None:
            raise KeyError(f"no documented range for {command} {option}")  # a bug, not input
        check_bounds(value, bounds, option)


def markdown_table() -> str:
    """The README table of option ranges."""
    rows = ["| command | option | allowed |", "|---|---|---|"]
    for command, table in RANGES.items():
        for option, bounds in table.items():
            allowed = SEED_HELP if bounds is SEED else describe_bounds(bounds)
            rows.append(f"| {command} | `{option}` | {allowed} |")
    for command, table in CHOICES.items():
        for option, choices in table.items():
            rows.append(f"| {command} | `{option}` | {', '.join(choices)} |")
    return "\n".join(rows)
