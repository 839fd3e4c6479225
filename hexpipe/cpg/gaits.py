"""Gaits: named presets of the CPG's target phase pattern, duty cycle and rate.

A gait is the paper's parameter tuple (phi_12, phi_23, phi_34, phi_45, phi_56, phi_61, epsilon, N):

- ``phase_diffs_rad``: phi_{k,k+1} between consecutive legs in the paper's order
  0 LF, 1 RF, 2 LM, 3 RM, 4 LR, 5 RR (phi_61 closes the ring RR -> LF). Convention:
  phi_ij = psi_i - psi_j, how far leg j's gait phase lags behind leg i's. Phases are *gait*
  phases (uniform in time, see ``network.py``), so phi = 2 pi * (time lag / period). The six
  values must sum to a multiple of 2 pi (the ring closes).
- ``duty``: epsilon, the fraction of the period a leg spends in stance.
- ``rate_cpm``: N, gait cycles per minute; the period is 60 / N seconds.

Presets. Each is written as the swing-onset time of every leg as a fraction of the period
(``swing_offsets``); phase differences follow as phi_{k,k+1} = 2 pi (offset_{k+1} - offset_k).

| gait     | epsilon | swing onsets (fraction of T)                  | in swing at once          |
|----------|---------|-----------------------------------------------|---------------------------|
| tripod   | 1/2     | {LF, RM, LR} 0, {RF, LM, RR} 1/2              | 3 (alternating tripods)   |
| tetrapod | 2/3     | {LR, RF} 0, {LM, RR} 1/3, {LF, RM} 2/3        | 2 (diagonal pairs)        |
| ripple   | 3/4     | left LR 0, LM 1/3, LF 2/3; right half a       | 1-2 (never two neighbours)|
|          |         | period later: RR 1/2, RM 5/6, RF 1/6          |                           |
| wave     | 5/6     | LR 0, LM 1/6, LF 2/6, RR 3/6, RM 4/6, RF 5/6  | 1                         |

All four are metachronal: on each side the swing travels from the rear leg to the front leg,
as in insects and in the hexapod gait literature, so a leg lifts only after the leg behind it
has put its foot down (tetrapod, ripple, wave). The paper gives only the tripod, (pi, 0, pi, 0,
pi, pi; 0.5), which the table reproduces. Ripple's duty cycle is our choice (between tetrapod
and wave). The rates are provisional: slower gaits get a lower N so that the swing (the fast
phase, 60 (1 - epsilon) / N s) stays within what the servos can follow.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from hexpipe.errors import HexpipeError
from hexpipe.robot.names import LEGS

TWO_PI = 2.0 * math.pi
N_LEGS = 6


def _wrap_2pi(x: float) -> float:
    """Wrap an angle to [0, 2 pi), snapping values within 1e-12 of 2 pi to 0."""
    y = math.fmod(x, TWO_PI)
    if y < 0.0:
        y += TWO_PI
    return 0.0 if abs(y - TWO_PI) < 1e-12 else y


@dataclass(frozen=True)
class Gait:
    """One gait: target phase differences, duty cycle and rate (see the module docstring)."""

    name: str
    phase_diffs_rad: tuple[float, ...]  # (6,) phi_12 .. phi_61 [rad]
    duty: float  # epsilon, stance fraction of the period [-]
    rate_cpm: float  # N [cycles/min]

    def __post_init__(self) -> None:
        diffs = tuple(float(p) for p in self.phase_diffs_rad)
        if len(diffs) != N_LEGS:
            raise HexpipeError(f"gait {self.name!r} needs 6 phase differences (phi_12..phi_61), "
                               f"got {len(diffs)}; give one per consecutive leg pair")
        object.__setattr__(self, "phase_diffs_rad", diffs)
        ring = math.remainder(sum(diffs), TWO_PI)
        if abs(ring) > 1e-6:
            raise HexpipeError(f"gait {self.name!r}: the phase differences sum to {sum(diffs):.4f}"
                               " rad, not a multiple of 2 pi; fix them so the ring of legs closes")
        if not 0.05 <= self.duty <= 0.95:
            raise HexpipeError(f"gait {self.name!r}: duty cycle {self.duty} is outside "
                               "[0.05, 0.95]; give the stance fraction of the period")
        if not (self.rate_cpm > 0.0 and math.isfinite(self.rate_cpm)):
            raise HexpipeError(f"gait {self.name!r}: rate {self.rate_cpm} cycles/min must be a "
                               "positive number")

    @property
    def period_s(self) -> float:
        """Gait period 60 / N [s]."""
        return 60.0 / self.rate_cpm

    def leg_phases_rad(self) -> tuple[float, ...]:
        """Target gait phase psi_k of every leg relative to LF (psi_0 = 0), in [0, 2 pi)."""
        psi = [0.0]
        for k in range(N_LEGS - 1):
            psi.append(psi[-1] - self.phase_diffs_rad[k])
        return tuple(_wrap_2pi(p) for p in psi)

    def swing_offsets(self) -> tuple[float, ...]:
        """Swing-onset time of every leg after LF's, as a fraction of the period, in [0, 1)."""
        return tuple(_wrap_2pi(-p) / TWO_PI for p in self.leg_phases_rad())

    def with_rate(self, rate_cpm: float) -> Gait:
        """The same gait at another rate N [cycles/min]."""
        return replace(self, rate_cpm=float(rate_cpm))

    @classmethod
    def from_dict(cls, d: dict) -> Gait:
        """Inverse of ``to_dict`` (extra keys such as period_s are ignored)."""
        return cls(name=str(d["name"]), phase_diffs_rad=tuple(float(p) for p in
                                                               d["phase_diffs_rad"]),
                   duty=float(d["duty"]), rate_cpm=float(d["rate_cpm"]))

    def to_dict(self) -> dict:
        return {"name": self.name, "phase_diffs_rad": list(self.phase_diffs_rad),
                "duty": self.duty, "rate_cpm": self.rate_cpm, "period_s": self.period_s,
                "swing_offsets": dict(zip(LEGS, self.swing_offsets()))}


def gait_from_offsets(name: str, swing_offsets: tuple[float, ...], duty: float,
                      rate_cpm: float) -> Gait:
    """Build a gait from each leg's swing-onset time (fraction of the period, LEGS order)."""
    if len(swing_offsets) != N_LEGS:
        raise HexpipeError(f"gait {name!r} needs 6 swing offsets (one per leg), "
                           f"got {len(swing_offsets)}")
    diffs = tuple(_wrap_2pi(TWO_PI * (swing_offsets[(k + 1) % N_LEGS] - swing_offsets[k]))
                  for k in range(N_LEGS))
    return Gait(name=name, phase_diffs_rad=diffs, duty=float(duty), rate_cpm=float(rate_cpm))


# Default rates [cycles/min]; provisional, the env exposes them in its config.
TRIPOD_RATE_CPM = 60.0
TETRAPOD_RATE_CPM = 45.0
RIPPLE_RATE_CPM = 40.0
WAVE_RATE_CPM = 30.0

GAITS: dict[str, Gait] = {
    # LF RF LM RM LR RR swing onsets
    "tripod": gait_from_offsets("tripod", (0, 1 / 2, 1 / 2, 0, 0, 1 / 2), 1 / 2,
                                TRIPOD_RATE_CPM),
    "tetrapod": gait_from_offsets("tetrapod", (2 / 3, 0, 1 / 3, 2 / 3, 0, 1 / 3), 2 / 3,
                                  TETRAPOD_RATE_CPM),
    "ripple": gait_from_offsets("ripple", (2 / 3, 1 / 6, 1 / 3, 5 / 6, 0, 1 / 2), 3 / 4,
                                RIPPLE_RATE_CPM),
    "wave": gait_from_offsets("wave", (2 / 6, 5 / 6, 1 / 6, 4 / 6, 0, 3 / 6), 5 / 6,
                              WAVE_RATE_CPM),
}


def get_gait(name: str, rate_cpm: float | None = None) -> Gait:
    """A preset gait by name, optionally at another rate N [cycles/min]."""
    try:
        gait = GAITS[name]
    except KeyError:
        raise HexpipeError(f"unknown gait {name!r}; choose one of: {', '.join(GAITS)}") from None
    return gait if rate_cpm is None else gait.with_rate(rate_cpm)
