"""`Trajectory`: one episode (sim) or one recording (robot) on a uniform time grid.

The common currency of the analysis room: `hexpipe eval` builds one per sim episode,
`hexpipe compare` builds one from a cleaned log and one from its replay through sim, and
`hexpipe.analysis.metrics.trajectory_metrics` turns either into the same metric table.

Frames and units:
- `quat_wxyz`: body orientation in the world, (w, x, y, z); R(q) maps body -> world vectors
  (MuJoCo `framequat` of the `imu` site). The same quaternion the observation builder takes.
- `ang_vel_body_radps`: body-frame angular velocity (gyro), x forward (roll), y left (pitch),
  z up (yaw).
- `pos_world_m`, `lin_vel_world_mps`, `lin_acc_world_mps2`: world frame, z up; the
  acceleration has gravity removed (a level robot at rest reads 0).
- Joint arrays are (N, 18) in `hexpipe.robot.names.JOINT_NAMES` order.
Optional fields are None where the source cannot provide them (a real log has no position);
metrics that need them are then reported as None.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

from hexpipe.robot.names import JOINT_NAMES

N_JOINTS = len(JOINT_NAMES)

_VECTOR_FIELDS = {  # field name -> columns (None: 1-D)
    "quat_wxyz": 4,
    "ang_vel_body_radps": 3,
    "pos_world_m": 3,
    "lin_vel_world_mps": 3,
    "lin_acc_world_mps2": 3,
    "joint_pos_rad": N_JOINTS,
    "joint_vel_radps": N_JOINTS,
    "joint_torque_nm": N_JOINTS,
    "joint_cmd_rad": N_JOINTS,
    "reward": None,
    "gait_phase_rad": None,
}


@dataclass
class Trajectory:
    """One episode / recording sampled on a uniform time grid (see module docstring)."""

    t_s: np.ndarray  # (N,) [s], strictly increasing, uniform step
    quat_wxyz: np.ndarray  # (N, 4) body orientation in world
    ang_vel_body_radps: np.ndarray  # (N, 3) [rad/s] body frame
    pos_world_m: np.ndarray | None = None  # (N, 3) [m] torso / imu site position
    lin_vel_world_mps: np.ndarray | None = None  # (N, 3) [m/s]
    lin_acc_world_mps2: np.ndarray | None = None  # (N, 3) [m/s^2], gravity removed
    joint_pos_rad: np.ndarray | None = None  # (N, 18) [rad]
    joint_vel_radps: np.ndarray | None = None  # (N, 18) [rad/s]
    joint_torque_nm: np.ndarray | None = None  # (N, 18) [N*m]
    joint_cmd_rad: np.ndarray | None = None  # (N, 18) [rad] commanded joint targets
    fell: bool = False
    mass_kg: float | None = None  # total robot mass, for cost of transport
    reward: np.ndarray | None = None  # (N,) per-step reward
    gait_phase_rad: np.ndarray | None = None  # (N,) [rad] the CPG's gait phase (LF hip), wrapped
    meta: dict = field(default_factory=dict)  # free-form provenance (source file, terrain, ...)

    def __post_init__(self) -> None:
        self.t_s = np.asarray(self.t_s, dtype=np.float64).reshape(-1)
        n = len(self.t_s)
        if n < 2:
            raise ValueError(f"a trajectory needs at least 2 samples, got {n}")
        if np.any(np.diff(self.t_s) <= 0):
            raise ValueError("trajectory time stamps must be strictly increasing")
        for f in fields(self):
            if f.name not in _VECTOR_FIELDS:
                continue
            value = getattr(self, f.name)
            if value is None:
                continue
            cols = _VECTOR_FIELDS[f.name]
            arr = np.asarray(value, dtype=np.float64)
            expected = (n,) if cols is None else (n, cols)
            if arr.shape != expected:
                raise ValueError(f"{f.name} has shape {arr.shape}, expected {expected}")
            setattr(self, f.name, arr)

    def __len__(self) -> int:
        return len(self.t_s)

    @property
    def dt_s(self) -> float:
        """Sample period [s] (median step)."""
        return float(np.median(np.diff(self.t_s)))

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0])

    def slice(self, start: int, stop: int) -> Trajectory:
        """Samples [start, stop) as a new trajectory (shares no arrays with this one)."""
        kwargs = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "t_s" or (f.name in _VECTOR_FIELDS and value is not None):
                kwargs[f.name] = np.array(value[start:stop])
            else:
                kwargs[f.name] = dict(value) if isinstance(value, dict) else value
        return Trajectory(**kwargs)


def from_truth_samples(samples: list[dict], rewards: list[float], fell: bool, model,
                       meta: dict) -> Trajectory:
    """A Trajectory from a sim episode's per-step ground truth (`env.unwrapped.truth()` at
    reset and after each step) and its rewards; `model` gives the robot's mass."""

    def stack(key: str) -> np.ndarray:
        return np.array([s[key] for s in samples])

    return Trajectory(t_s=stack("t_s"), quat_wxyz=stack("quat_wxyz"),
                      ang_vel_body_radps=stack("ang_vel_body_radps"),
                      pos_world_m=stack("pos_world_m"),
                      lin_vel_world_mps=stack("lin_vel_world_mps"),
                      lin_acc_world_mps2=stack("lin_acc_world_mps2"),
                      joint_pos_rad=stack("joint_pos_rad"),
                      joint_vel_radps=stack("joint_vel_radps"),
                      joint_torque_nm=stack("joint_torque_nm"),
                      joint_cmd_rad=stack("joint_targets_rad"), fell=bool(fell),
                      mass_kg=float(model.body_subtreemass[1]), reward=np.array(rewards),
                      gait_phase_rad=(stack("gait_phase_rad")
                                      if all("gait_phase_rad" in s for s in samples) else None),
                      meta=meta)
