"""From oscillator states to the 18 joint-angle references (the CPG's output).

Per leg, with R the limit-cycle radius and (u, v) the paper-frame state of the joint's own
oscillator (knee and ankle oscillators lock in phase with their hip, see ``network.py``):

    hip   = home_hip   - hip_amp * hip_scale * u_hip / R
    knee  = home_knee  + knee_lift * max(v_knee, 0) / R
    ankle = home_ankle - ankle_compensation * knee_lift * max(v_ankle, 0) / R

Why these shapes (joint signs as in ``hexpipe.robot.names``: hip + swings the foot forward,
knee + lifts the femur, ankle + turns the tibia up/outward):

- Swing is v >= 0 (eq. 5), where the angle runs 0 -> pi and u falls from R to -R: the hip
  rises from home - hip_amp to home + hip_amp, i.e. the foot moves forward throughout swing.
  In stance (v < 0, a fraction eps of the period) u climbs back and the hip sweeps backwards
  throughout stance, which is what pushes the body forward. The time the hip moves backwards
  is exactly the duty cycle eps.
- The knee lifts the femur only in swing (max(v, 0)), by up to knee_lift at mid-swing, and is
  at its home angle all through stance, so the stance foot stays on the ground.
- Lifting the femur by d also turns the tibia up by d; the ankle takes it back
  (ankle_compensation = 1) so the tibia keeps its standing orientation and the foot rises
  about straight up under the leg instead of swinging outwards.

``hip_scale`` (6,) multiplies each leg's hip amplitude (the policy's turn command). The
numbers are provisional; the env owner tunes them for the robot.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from hexpipe.robot.spec import JETHEXA

N_OSC = 18


@dataclass(frozen=True)
class JointMapping:
    """Standing pose and gait amplitudes of the oscillator -> joint mapping."""

    # (hip, knee, ankle) [rad]: the JetHexa's standing pose (hexpipe.robot.spec)
    home_rad: tuple[float, float, float] = JETHEXA.home_leg_rad
    hip_amp_rad: float = 0.25  # hip half-stroke [rad]
    knee_lift_rad: float = 0.45  # femur lift at mid-swing [rad] (~3.4 cm foot clearance)
    ankle_compensation: float = 1.0  # fraction of the femur lift the ankle cancels [-]

    def to_dict(self) -> dict:
        d = asdict(self)
        d["home_rad"] = list(self.home_rad)
        return d

    def home_pose(self) -> np.ndarray:
        """(18,) standing joint angles [rad], JOINT_NAMES order."""
        return np.tile(np.asarray(self.home_rad, dtype=float), 6)

    @classmethod
    def from_dict(cls, d: dict) -> JointMapping:
        """Inverse of `to_dict` (YAML / JSON lists back to the tuple)."""
        d = dict(d)
        if "home_rad" in d:
            d["home_rad"] = tuple(float(x) for x in d["home_rad"])
        return cls(**d)


def blend_mappings(old: JointMapping, new: JointMapping, weight: float) -> JointMapping:
    """Every field of the mapping `weight` of the way from `old` to `new` (0: old, 1: new): a
    policy switch between policies with different gait shapes (hip stroke, knee lift) moves the
    joint references over the handover instead of in one tick."""
    if weight >= 1.0 or old == new:
        return new
    w = max(float(weight), 0.0)
    return JointMapping(
        home_rad=tuple(a + w * (b - a) for a, b in zip(old.home_rad, new.home_rad)),
        hip_amp_rad=old.hip_amp_rad + w * (new.hip_amp_rad - old.hip_amp_rad),
        knee_lift_rad=old.knee_lift_rad + w * (new.knee_lift_rad - old.knee_lift_rad),
        ankle_compensation=old.ankle_compensation
        + w * (new.ankle_compensation - old.ankle_compensation))


def blend_rates(old_cpm: float, new_cpm: float, weight: float) -> float:
    """The nominal gait rate `weight` of the way from `old_cpm` to `new_cpm`: a switch between
    policies trained at different rates moves N0 over the handover, as `blend_mappings` moves
    the gait shape (`runtime.terrain.PolicySwitcher`, `learn.handover`)."""
    if weight >= 1.0 or old_cpm == new_cpm:
        return new_cpm
    return weight * new_cpm + (1.0 - weight) * old_cpm


def joint_targets_uv(u: np.ndarray, v: np.ndarray, mapping: JointMapping, amplitude_R: float,
                     hip_scale: np.ndarray | None = None) -> np.ndarray:
    """Joint references (18,) [rad] from paper-frame oscillator outputs u, v (each (18,))."""
    return JointMapper(mapping, amplitude_R)(np.asarray(u, dtype=float),
                                             np.asarray(v, dtype=float), hip_scale)


def joint_targets(state: np.ndarray, mapping: JointMapping, amplitude_R: float,
                  hip_scale: np.ndarray | None = None) -> np.ndarray:
    """Joint references (18,) [rad] from a paper-frame CPG state (18, 2) [u, v]."""
    st = np.asarray(state, dtype=float)
    return joint_targets_uv(st[:, 0], st[:, 1], mapping, amplitude_R, hip_scale)


class JointMapper:
    """The mapping of the module docstring with its constant gains precomputed; the
    controller keeps one and calls it 50 times per simulated second."""

    def __init__(self, mapping: JointMapping, amplitude_R: float) -> None:
        inv_r = 1.0 / amplitude_R
        self._home = mapping.home_pose()
        self._hip_gain = -mapping.hip_amp_rad * inv_r
        self._ones = np.ones(6)
        self._gain_u = np.zeros(N_OSC)
        self._gain_u_hips = self._gain_u[0::3]  # view: the hip gains, written per call
        self._gain_v = np.zeros(N_OSC)
        self._gain_v[1::3] = mapping.knee_lift_rad * inv_r
        self._gain_v[2::3] = -mapping.ankle_compensation * mapping.knee_lift_rad * inv_r

    def __call__(self, u: np.ndarray, v: np.ndarray,
                 hip_scale: np.ndarray | None = None) -> np.ndarray:
        """Joint references (18,) [rad]; ``hip_scale`` (6,) per-leg hip amplitude factor."""
        np.multiply(self._ones if hip_scale is None else hip_scale, self._hip_gain,
                    out=self._gain_u_hips)
        out = np.maximum(v, 0.0)
        out *= self._gain_v
        out += self._home
        out += self._gain_u * u
        return out
