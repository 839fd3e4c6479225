"""The one observation pipeline: a `SensorFrame` in, the policy's observation out (numpy only).

    per-joint readings with stamps  ->  per-joint velocities (each joint's own two latest
    readings)  ->  attitude (`AttitudeFilter` on gyro + accel, unless the device gives a
    quaternion)  ->  stance (given: the commanded CPG phase)  ->  body velocity
    (`BodyVelocityEstimator`, or the sim's velocimeter with lin_vel_source "true")  ->
    `build_observation`

The training env (`hexpipe.sim.env`), the robot loop (`hexpipe.runtime.loop.ControlLoop`) and
with it `hexpipe run` and `hexpipe compare --closed-loop` call `ObservationPipeline.update`; no
other code turns sensor readings into an observation.

Joint velocities: the servos report none, and a round-robin bus reads each joint at its own
time (`hexpipe.control.bus_model`), so a joint's velocity is (q_new - q_old) / (t_new - t_old)
of that joint's two latest readings, held until its next reading; 0 until it has two.
The estimator's leg odometry takes the joint angles brought to the frame's time with those
velocities (q + qd (t_frame - t_joint)), so a joint read 100 ms ago does not look frozen.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from hexpipe.control.attitude import AttitudeFilter
from hexpipe.control.estimator import BodyVelocityEstimator, EstimatorConfig
from hexpipe.control.frame import SensorFrame, joint_stamps
from hexpipe.control.observation import build_observation
from hexpipe.control.quaternion import remove_yaw

N_JOINTS = 18
LinVelSource = Literal["true", "estimated"]
AttitudeObs = Literal["quat", "heading_free"]


class ObservationPipeline:
    """Stateful: call `reset()` at the start of an episode / run, then `update` every period.

    Args:
        period_s: control period [s] (the estimator's nominal step).
        lin_vel_source: "estimated" (IMU + leg odometry) or "true" (the frame's
            `extra["lin_vel_body_mps"]`, a sim velocimeter; a frame without one, as from
            the robot, falls back to the estimator).
        estimator: estimator settings.
        attitude_tau_s: attitude filter time constant [s].
        attitude_obs: what the observation's quaternion slot holds: "quat" the filter's
            orientation (its yaw the integral of the biased gyro), "heading_free" the same
            with the yaw removed (`quaternion.remove_yaw`: roll and pitch only, z slot 0).
    """

    def __init__(self, period_s: float, lin_vel_source: LinVelSource = "estimated",
                 estimator: EstimatorConfig | None = None, attitude_tau_s: float = 1.0,
                 attitude_obs: AttitudeObs = "quat") -> None:
        if lin_vel_source not in ("true", "estimated"):
            raise ValueError(f"lin_vel_source {lin_vel_source!r} is not 'true' or 'estimated'")
        if attitude_obs not in ("quat", "heading_free"):
            raise ValueError(f"attitude_obs {attitude_obs!r} is not 'quat' or 'heading_free'")
        self.heading_free = attitude_obs == "heading_free"
        self.period_s = float(period_s)
        self.lin_vel_source = lin_vel_source
        self.estimator = BodyVelocityEstimator(self.period_s, estimator)
        self.attitude = AttitudeFilter(tau_s=attitude_tau_s)
        self.reset()

    def reset(self) -> None:
        self.estimator.reset()
        self.attitude.reset()
        self.attitude.initialized = False
        self._prev_q: np.ndarray | None = None
        self._prev_stamps = np.full(N_JOINTS, -np.inf)
        self._prev_imu_stamp = -np.inf
        self._prev_frame_stamp = -np.inf
        self.joint_vel = np.zeros(N_JOINTS)
        self.quat = np.array([1.0, 0.0, 0.0, 0.0])
        self.lin_vel = np.zeros(3)
        self.stance = np.ones(6, dtype=bool)
        self.accel = np.zeros(3)  # the last frame's accelerometer [m/s^2] (terrain classifier)

    def update(self, frame: SensorFrame, stance: np.ndarray | None) -> np.ndarray:
        """One period: the observation (46,) float32 for `frame`; state kept for the next."""
        q = frame.joint_pos_rad
        stamps = joint_stamps(frame)
        # Per-joint velocities from each joint's own two latest readings.
        if self._prev_q is None:
            self._prev_q = q.copy()
            self._prev_stamps = stamps.copy()
        else:
            fresh = stamps > self._prev_stamps
            idx = fresh.nonzero()[0]
            if len(idx) == N_JOINTS:
                self.joint_vel = (q - self._prev_q) / (stamps - self._prev_stamps)
                self._prev_q = q.copy()
                self._prev_stamps = stamps.copy()
            elif len(idx):  # a round-robin bus: a few joints are new (on Python floats:
                # cheaper than masks or numpy scalars; the same IEEE arithmetic)
                prev_q, prev_t, vel = self._prev_q, self._prev_stamps, self.joint_vel
                qs, ts = q[idx].tolist(), stamps[idx].tolist()
                pq, pt = prev_q[idx].tolist(), prev_t[idx].tolist()
                vel[idx] = [(a - b) / (c - d) for a, b, c, d in zip(qs, pq, ts, pt)]
                prev_q[idx] = qs
                prev_t[idx] = ts
        # Attitude: the device's own quaternion if it has one, else the one filter.
        gyro, accel = frame.gyro_body_radps, frame.accel_body_mps2
        self.accel = accel
        if frame.quat_wxyz is not None:
            self.quat = np.asarray(frame.quat_wxyz, dtype=np.float64)
        elif not self.attitude.initialized:
            if np.isfinite(accel).all():
                self.quat = self.attitude.reset(accel)
        else:
            dt_imu = frame.imu_stamp_s - self._prev_imu_stamp
            if dt_imu > 0:
                self.quat = self.attitude.update(gyro, accel, dt_imu)
        self._prev_imu_stamp = frame.imu_stamp_s
        self.stance = (np.ones(6, dtype=bool) if stance is None
                       else np.asarray(stance, dtype=bool).reshape(6))
        # Body velocity.
        measured = frame.extra.get("lin_vel_body_mps") if frame.extra else None
        dt = frame.stamp_s - self._prev_frame_stamp
        self._prev_frame_stamp = frame.stamp_s
        if self.lin_vel_source == "true" and measured is not None:
            self.lin_vel = np.asarray(measured, dtype=np.float64)
        elif dt > 0:  # a frame seen again (observation latency) leaves the estimate as is
            age = frame.stamp_s - stamps
            q_now = q + self.joint_vel * np.where(np.isfinite(age), age, 0.0)
            self.lin_vel = self.estimator.update(gyro, accel, self.quat, q_now, self.stance,
                                                 dt_s=dt if dt < np.inf else None)
        quat_obs = remove_yaw(self.quat) if self.heading_free else self.quat
        return build_observation(quat_obs, self.lin_vel, gyro, q, self.joint_vel)
