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
from hexpipe.control.quaternion import heading_twist, quat_conj, quat_mul, remove_yaw

N_JOINTS = 18
LinVelSource = Literal["true", "estimated"]
AttitudeObs = Literal["quat", "heading_free", "heading_relative"]
ATTITUDE_OBS = ("quat", "heading_free", "heading_relative")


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
            with the yaw removed (`quaternion.remove_yaw`: roll and pitch only, z slot 0),
            "heading_relative" the filter's orientation on the gyro less a bias averaged from
            stationary readings (`set_gyro_bias`, called once per run before the walk), its
            yaw relative to the heading at the first frame after `reset`.
        gyro_bias_samples: heading_relative: how many stationary readings the caller
            averages (`needs_gyro_bias` tells it to).

    Heading-relative attitude, one code path: the env (training) draws the stationary
    readings from the sensor model (`SimRobot.stationary_gyro`: the episode's bias + white
    noise), `ControlLoop` asks the backend (`stationary_gyro(n)`: the `sim` backend the same
    SimRobot draw, the robot n real IMU samples while it stands still before the walk), and
    both hand them to `set_gyro_bias`.
    """

    def __init__(self, period_s: float, lin_vel_source: LinVelSource = "estimated",
                 estimator: EstimatorConfig | None = None, attitude_tau_s: float = 1.0,
                 attitude_obs: AttitudeObs = "quat", gyro_bias_samples: int = 100) -> None:
        if lin_vel_source not in ("true", "estimated"):
            raise ValueError(f"lin_vel_source {lin_vel_source!r} is not 'true' or 'estimated'")
        if attitude_obs not in ATTITUDE_OBS:
            raise ValueError(f"attitude_obs {attitude_obs!r} is not one of "
                             f"{', '.join(ATTITUDE_OBS)}")
        self.attitude_obs = attitude_obs
        self.heading_free = attitude_obs == "heading_free"
        self.heading_relative = attitude_obs == "heading_relative"
        self.gyro_bias_samples = int(gyro_bias_samples)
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
        self.gyro_bias = np.zeros(3)
        self._heading_ref: np.ndarray | None = None  # heading_relative: conj(start heading)

    @property
    def needs_gyro_bias(self) -> bool:
        """Whether the caller should hand `set_gyro_bias` stationary readings after `reset`."""
        return self.heading_relative

    def set_gyro_bias(self, stationary_gyro_radps: np.ndarray) -> np.ndarray:
        """The gyro bias the attitude filter subtracts (heading_relative): the mean of
        `stationary_gyro_radps` (n, 3), readings of the robot at rest. Returns it."""
        samples = np.asarray(stationary_gyro_radps, dtype=np.float64).reshape(-1, 3)
        if len(samples) == 0 or not np.isfinite(samples).all():
            raise ValueError("stationary gyro readings must be finite and at least one")
        self.gyro_bias = samples.mean(axis=0)
        return self.gyro_bias.copy()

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
        gyro_att = gyro - self.gyro_bias if self.heading_relative else gyro
        if frame.quat_wxyz is not None:
            self.quat = np.asarray(frame.quat_wxyz, dtype=np.float64)
        elif not self.attitude.initialized:
            if np.isfinite(accel).all():
                self.quat = self.attitude.reset(accel)
        else:
            dt_imu = frame.imu_stamp_s - self._prev_imu_stamp
            if dt_imu > 0:
                self.quat = self.attitude.update(gyro_att, accel, dt_imu)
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
        if self.heading_free:
            quat_obs = remove_yaw(self.quat)
        elif self.heading_relative:
            if self._heading_ref is None:
                self._heading_ref = quat_conj(heading_twist(self.quat))
            quat_obs = quat_mul(self._heading_ref, self.quat)
            if quat_obs[0] < 0:
                quat_obs = -quat_obs
        else:
            quat_obs = self.quat
        return build_observation(quat_obs, self.lin_vel, gyro, q, self.joint_vel)
