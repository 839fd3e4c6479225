"""Excitation signals for system identification (`hexpipe run --excite`; numpy only).

The named joints follow `stand pose + amplitude * signal(t)`, every other joint holds the stand
pose. `signal` is in [-1, 1] and starts and ends at 0 with zero slope (a raised-cosine fade of
`fade_s` at each end), so the first and last commands are the stand pose.

- `chirp`: a log-swept sine from `f_min_hz` to `f_max_hz` over the run (equal time per octave,
  so the slow end, where the servo tracks, and the fast end, where it lags, both get samples).
- `multisine`: a sum of `n_sines` sines at log-spaced multiples of `f_min_hz` in the same band,
  Schroeder phases (phi_k = -pi k (k - 1) / N, a low crest factor), scaled to peak 1.

The band (default 0.2 .. 3 Hz): the HX-35H turns at ~5.8 rad/s unloaded and the runtime's rate
clamp is 5 rad/s, so a sine of amplitude A is followed up to f = 5 / (2 pi A) (3 Hz at A = 0.25
rad); the bus reads each servo every ~0.12 s (round-robin), which samples joint states at
~8 Hz a joint, so content above ~3-4 Hz is aliased in the readback anyway. `band_for` lowers
`f_max_hz` so that amplitude * 2 pi f_max stays within 80 % of that rate clamp.
"""

from __future__ import annotations

import fnmatch
import math
import re
from dataclasses import asdict, dataclass

import numpy as np

from hexpipe.errors import HexpipeError

KINDS = ("chirp", "multisine")
F_MIN_HZ = 0.2
F_MAX_HZ = 3.0


def match_joints(pattern: str, names: tuple[str, ...] | list[str]) -> list[int]:
    """Indices of the joints that `pattern` names: a glob ('knee_*' matches '*_knee' style
    names too: the glob is tried against the name and against its parts), comma-separated
    globs, or a regex; nothing matched -> one-line HexpipeError."""
    picked: set[int] = set()
    for part in [p.strip() for p in pattern.split(",") if p.strip()]:
        for i, name in enumerate(names):
            if fnmatch.fnmatchcase(name, part) or any(
                    fnmatch.fnmatchcase(x, part.strip("*_")) for x in name.split("_")):
                picked.add(i)
        if not picked:
            try:
                rx = re.compile(part)
            except re.error:
                continue
            picked.update(i for i, name in enumerate(names) if rx.fullmatch(name))
    if not picked:
        raise HexpipeError(f"--joints '{pattern}' matches no joint; joint names are "
                           f"{names[0]} .. {names[-1]} (e.g. 'knee', 'RF_*', '*_ankle', "
                           "'LF_hip,RR_knee')")
    return sorted(picked)


def band_for(amplitude_rad: float, max_speed_radps: float = 5.0) -> tuple[float, float]:
    """The frequency band [Hz] for this amplitude (see the module docstring)."""
    f_max = min(F_MAX_HZ, 0.8 * max_speed_radps / (2 * math.pi * max(amplitude_rad, 1e-9)))
    return F_MIN_HZ, max(f_max, 2 * F_MIN_HZ)


@dataclass(frozen=True)
class ExcitationSpec:
    """What the recording's metadata (`excitation`) holds; enough to rebuild the signal."""

    kind: str  # chirp | multisine
    joints: tuple[str, ...]
    amplitude_rad: float
    seconds: float
    f_min_hz: float = F_MIN_HZ
    f_max_hz: float = F_MAX_HZ
    fade_s: float = 1.0
    n_sines: int = 12
    pattern: str = ""

    def to_dict(self) -> dict:
        d = asdict(self)
        d["joints"] = list(self.joints)
        d["formula"] = "target = stand_pose + amplitude_rad * signal(t) on joints; t from start"
        return d


def make_spec(kind: str, pattern: str, amplitude_rad: float, seconds: float,
              names: tuple[str, ...], max_speed_radps: float = 5.0) -> ExcitationSpec:
    if kind not in KINDS:
        raise HexpipeError(f"--excite '{kind}' is not known; use one of {', '.join(KINDS)}")
    idx = match_joints(pattern, names)
    f_min, f_max = band_for(amplitude_rad, max_speed_radps)
    fade = min(1.0, seconds / 4.0)
    return ExcitationSpec(kind=kind, joints=tuple(names[i] for i in idx),
                          amplitude_rad=float(amplitude_rad), seconds=float(seconds),
                          f_min_hz=f_min, f_max_hz=f_max, fade_s=fade, pattern=pattern)


def fade(t: np.ndarray, seconds: float, fade_s: float) -> np.ndarray:
    """Raised-cosine window: 0 at t <= 0 and t >= seconds, 1 in between after fade_s."""
    t = np.asarray(t, dtype=np.float64)
    up = np.clip(t / fade_s, 0.0, 1.0)
    down = np.clip((seconds - t) / fade_s, 0.0, 1.0)
    return 0.25 * (1 - np.cos(np.pi * up)) * (1 - np.cos(np.pi * down))


def multisine_freqs(spec: ExcitationSpec) -> np.ndarray:
    f = np.geomspace(spec.f_min_hz, spec.f_max_hz, spec.n_sines)
    return np.unique(np.maximum(1, np.round(f / spec.f_min_hz))) * spec.f_min_hz


def raw_signal(spec: ExcitationSpec, t: np.ndarray) -> np.ndarray:
    """The unfaded signal, peak 1."""
    t = np.asarray(t, dtype=np.float64)
    if spec.kind == "chirp":
        f0, f1, T = spec.f_min_hz, spec.f_max_hz, spec.seconds
        k = math.log(f1 / f0)
        phase = 2 * math.pi * f0 * T / k * (np.exp(k * np.clip(t, 0, T) / T) - 1.0)
        return np.sin(phase)
    freqs = multisine_freqs(spec)
    n = len(freqs)
    phases = -np.pi * np.arange(1, n + 1) * np.arange(n) / n
    grid = np.arange(0.0, 1.0 / spec.f_min_hz, 0.002)  # one period of the lowest line
    norm = np.abs(np.sin(2 * np.pi * np.outer(grid, freqs) + phases).sum(axis=1)).max()
    out = np.sin(2 * np.pi * np.multiply.outer(t, freqs) + phases).sum(axis=-1)
    return out / norm


def signal(spec: ExcitationSpec, t: np.ndarray) -> np.ndarray:
    """signal(t) in [-1, 1]: the raw signal times the fade window."""
    return raw_signal(spec, t) * fade(t, spec.seconds, spec.fade_s)


class _NoGait:
    rate_cpm = 0.0


class ExcitationDriver:
    """Stands in for the CPG in the control loop: `step(dt, command)` -> 18 joint targets.

    The targets then pass the same `SafetyLayer.filter` (joint limits, rate clamp, trips,
    stand-down) as the CPG's do.
    """

    gait = _NoGait()

    def __init__(self, spec: ExcitationSpec, stand_pose_rad: np.ndarray,
                 names: tuple[str, ...]) -> None:
        self.spec = spec
        self.stand = np.asarray(stand_pose_rad, dtype=np.float64).copy()
        self.mask = np.array([n in spec.joints for n in names], dtype=np.float64)
        self.t_s = 0.0

    def reset(self, rng=None) -> None:  # noqa: ARG002 - the CPG's signature
        self.t_s = 0.0

    def step(self, dt: float, command=None) -> np.ndarray:  # noqa: ARG002
        s = float(signal(self.spec, np.array(self.t_s)))
        self.t_s += dt
        self._s = s
        return self.stand + self.spec.amplitude_rad * s * self.mask

    def state_dict(self) -> dict:
        return {"excite_t_s": self.t_s, "signal": getattr(self, "_s", 0.0)}

    def to_config(self) -> dict:
        return {"excitation": self.spec.to_dict()}
