"""`SensorFrame`: one reading of everything the robot senses (sim and hardware alike).

It lives in `control/` because the observation pipeline consumes it and both the simulated
robot (`hexpipe.sim.robot`) and the hardware backends (`hexpipe.runtime`) produce it.
Per-joint reading times ride in `extra["joint_pos_stamps_s"]` (18,) when the bus reads joints
at different times (`hexpipe.control.bus_model`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class SensorFrame:
    """One reading of everything the robot senses. Times are the backend clock [s]."""

    stamp_s: float  # when this frame was assembled
    joint_pos_rad: np.ndarray  # (18,) JOINT_NAMES order, hexpipe sign conventions
    joint_pos_stamp_s: float  # when the joint positions were read (staleness check)
    gyro_body_radps: np.ndarray  # (3,) body frame
    accel_body_mps2: np.ndarray  # (3,) body frame, gravity included as an IMU reports it
    imu_stamp_s: float  # when the IMU was read
    quat_wxyz: np.ndarray | None = None  # IMU orientation if the device gives one (DMP / sim)
    extra: dict = field(default_factory=dict)  # e.g. {"vin_mv": ..., "temp_c": [...]}


def joint_stamps(frame: SensorFrame) -> np.ndarray:
    """(18,) reading time of each joint: the per-joint stamps if given, else the frame's."""
    per_joint = frame.extra.get("joint_pos_stamps_s") if frame.extra else None
    if per_joint is not None:
        return np.asarray(per_joint, dtype=np.float64).reshape(18)
    return np.full(18, float(frame.joint_pos_stamp_s))
