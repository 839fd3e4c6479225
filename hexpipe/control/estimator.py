"""Body linear velocity from what the robot senses: IMU + leg kinematics (numpy only).

The MPU6050 measures no velocity and the servos report no joint velocity, but the policy's
observation has both (see `control/observation.py`). The robot runtime and the sim env's
"robot-like sensors" mode call this one estimator so the policy sees the same kind of estimate in
training and on the robot.

Model (a complementary filter, body frame x fwd, y left, z up):

1. Prediction from the accelerometer. The IMU reports specific force f = a - g (gravity
   included: about +9.81 m/s^2 on z when level and still). With R the body->world rotation from
   the IMU quaternion, the body-frame acceleration is a_b = f + R^T g_world, and the body-frame
   velocity obeys dv_b/dt = a_b - omega x v_b. Integration drifts (bias, orientation error), so
   the integrated velocity leaks towards zero with time constant `leak_tau_s` while no leg
   correction is available.
2. Correction from leg odometry. A stance foot is static in the world, so in the body frame
   0 = v_b + omega x p_i + dp_i/dt  =>  v_leg = -(dp_i/dt + omega x p_i),
   averaged over the stance legs, p_i from forward kinematics (`JETHEXA.foot_positions_body`)
   and dp_i/dt by finite differences of consecutive joint positions (the pipeline brings each
   joint's reading to the frame time with its own velocity first). (The simpler
   v = -dp/dt misses the rotation term omega x p, which matters when the body yaws.)
   The estimate moves towards v_leg with time constant `leg_tau_s`. With no stance leg (or on
   the first call) only the prediction runs.

Stance is an input (`stance_mask`): the runtime takes it from the commanded CPG phase;
`stance_from_foot_height` gives a kinematic alternative when no CPG phase is at hand.
Quantized joint angles (0.24 deg) make dp/dt noisy (about 0.2 rad/s per joint at 50 Hz, a few
cm/s at the foot); `leg_tau_s` trades that noise against lag.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from hexpipe.config import bounded
from hexpipe.robot.spec import JETHEXA, JetHexaSpec

GRAVITY_MPS2 = 9.81


def quat_to_matrix(quat_wxyz: np.ndarray) -> np.ndarray:
    """Rotation matrix (body -> world) of a unit quaternion (w, x, y, z)."""
    q = np.asarray(quat_wxyz, dtype=np.float64).reshape(4)
    n = np.linalg.norm(q)
    w, x, y, z = q / n if n > 0 else (1.0, 0.0, 0.0, 0.0)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def tilt_angle_rad(quat_wxyz: np.ndarray) -> float:
    """Angle between the body z axis and world up [rad] (0 level, pi upside down)."""
    up_z = quat_to_matrix(quat_wxyz)[2, 2]
    return float(np.arccos(np.clip(up_z, -1.0, 1.0)))


def foot_positions_body(joint_pos_rad: np.ndarray, spec: JetHexaSpec = JETHEXA) -> np.ndarray:
    """Forward kinematics: (18,) joint angles -> (6, 3) foot centres in the torso frame [m]."""
    return spec.foot_positions_body(joint_pos_rad)


def stance_from_foot_height(feet_body_m: np.ndarray, quat_wxyz: np.ndarray,
                            margin_m: float = 0.012) -> np.ndarray:
    """Stance guess from kinematics: feet within `margin_m` of the lowest foot (world z)."""
    z_world = (quat_to_matrix(quat_wxyz) @ np.asarray(feet_body_m).T)[2]
    return z_world <= z_world.min() + margin_m


@dataclass(frozen=True)
class EstimatorConfig:
    leg_tau_s: float = bounded(0.08, gt=0, le=10)  # pull towards leg odometry [s]
    leak_tau_s: float = bounded(1.0, gt=0, le=100)  # leak of the integrated accel velocity [s]
    gravity_mps2: float = bounded(GRAVITY_MPS2, gt=9, lt=10.5)
    max_leg_speed_mps: float = bounded(1.5, gt=0, le=10)  # faster leg-odometry samples: glitches
    # Slip rejection: a stance leg whose odometry velocity is further than this from the
    # median of the stance legs' is slipping (or not touching): left out. 0: off (all kept).
    slip_tol_mps: float = bounded(0.0, ge=0, le=10)

    def to_dict(self) -> dict:
        return asdict(self)


class BodyVelocityEstimator:
    """Complementary filter of accelerometer integration and stance-leg odometry."""

    def __init__(self, dt_s: float, config: EstimatorConfig | None = None,
                 spec: JetHexaSpec = JETHEXA) -> None:
        if dt_s <= 0:
            raise ValueError(f"dt_s must be positive, got {dt_s}")
        self.dt_s = float(dt_s)
        self.config = config or EstimatorConfig()
        self.spec = spec
        self.reset()

    def reset(self) -> None:
        """Forget the state: velocity zero, no previous foot positions."""
        self.v_body_mps = np.zeros(3)
        self.v_leg_mps: np.ndarray | None = None  # last leg-odometry sample (for logging)
        self._prev_feet: np.ndarray | None = None
        self.legs_used = 0  # stance legs the last leg-odometry sample averaged

    @staticmethod
    def _consistent(v_legs: np.ndarray, ok: np.ndarray, tol_mps: float) -> np.ndarray:
        """Legs whose velocity is within `tol_mps` of the median of the `ok` legs'.

        A foot on the ground moves with the body (all stance legs agree); a slipping foot,
        or one the CPG phase calls stance but that hangs over a hole, does not. The median
        of 3 or more legs ignores one such leg; if none agrees, the median leg is kept."""
        med = np.median(v_legs[ok], axis=0)
        dist = np.linalg.norm(v_legs - med, axis=1)
        keep = dist <= tol_mps
        if not (keep & ok).any():
            keep = dist <= dist[ok].min()
        return keep

    def update(self, gyro_radps: np.ndarray, accel_with_gravity_mps2: np.ndarray,
               quat_wxyz: np.ndarray, joint_pos_rad: np.ndarray, stance_mask: np.ndarray,
               dt_s: float | None = None) -> np.ndarray:
        """One filter step; returns the body-frame linear velocity estimate (3,) [m/s].

        `dt_s` overrides the nominal period (e.g. the measured time between joint readings).
        """
        dt = self.dt_s if dt_s is None or dt_s <= 0 else float(dt_s)
        cfg = self.config
        omega = np.asarray(gyro_radps, dtype=np.float64).reshape(3)
        f = np.asarray(accel_with_gravity_mps2, dtype=np.float64).reshape(3)
        rot = quat_to_matrix(quat_wxyz)
        g_body = rot.T @ np.array([0.0, 0.0, -cfg.gravity_mps2])
        a_body = f + g_body
        v = self.v_body_mps
        v = v + dt * (a_body - np.cross(omega, v))

        feet = foot_positions_body(joint_pos_rad, self.spec)
        stance = np.asarray(stance_mask, dtype=bool).reshape(6)
        self.v_leg_mps = None
        self.legs_used = 0
        if self._prev_feet is not None and stance.any():
            dp_dt = (feet - self._prev_feet) / dt
            v_legs = -(dp_dt + np.cross(omega, feet))[stance]
            ok = np.linalg.norm(v_legs, axis=1) <= cfg.max_leg_speed_mps
            if cfg.slip_tol_mps > 0 and ok.sum() >= 3:
                ok = ok & self._consistent(v_legs, ok, cfg.slip_tol_mps)
            self.legs_used = int(ok.sum())
            if ok.any():
                self.v_leg_mps = v_legs[ok].mean(axis=0)
                gain = dt / (cfg.leg_tau_s + dt)
                v = v + gain * (self.v_leg_mps - v)
        if self.v_leg_mps is None:
            # Leak only while dead-reckoning: applied always, it would bias the fused estimate
            # towards zero by leg_tau / leak_tau (7 % at the defaults).
            v = v * (1.0 - min(dt / cfg.leak_tau_s, 1.0))
        self._prev_feet = feet
        if not np.all(np.isfinite(v)):
            v = np.zeros(3)  # a NaN input must not poison every later estimate
        self.v_body_mps = v
        return v.copy()
