"""The one attitude filter: gyro integration corrected towards the accelerometer's gravity.

The JetHexa's MPU6050 is read raw (no DMP), so the robot's orientation is this filter's; the
observation pipeline (`hexpipe.control.pipeline`) runs it for the robot, the simulation and
log replay alike (`hexpipe.analysis.cleaning.estimate_orientation` loops it over a log).

The quaternion q (w, x, y, z) is the body's orientation in the world frame, the convention of
MuJoCo's `framequat` sensor (v_world = q v_body q*), so the sim and the robot feed the policy
the same thing. World z is up; yaw is not observable from gravity and drifts with the gyro.

Update (Mahony's passive complementary filter without the integral term):
    up_est  = R(q)^T e_z                      gravity direction the estimate predicts (body)
    up_meas = accel / |accel|                 what the accelerometer says (specific force)
    omega   = gyro + (1 / tau_s) * (up_meas x up_est)
    q      <- q * exp(omega * dt / 2)
Small tilt errors decay with time constant `tau_s`: short trusts the accelerometer, long the
gyro. The correction is skipped while |accel| is outside `accel_gate_g` (the body is
accelerating, so the accelerometer is not measuring gravity).
"""

from __future__ import annotations

import math

import numpy as np

from hexpipe.control.quaternion import quat_mul

STANDARD_GRAVITY_MPS2 = 9.80665


def quat_from_rotvec(rotvec: np.ndarray) -> np.ndarray:
    """exp of a rotation vector [rad] as a unit quaternion (w, x, y, z)."""
    angle = float(np.linalg.norm(rotvec))
    if angle < 1e-12:
        return np.array([1.0, *(0.5 * np.asarray(rotvec))])
    axis = np.asarray(rotvec) / angle
    return np.array([np.cos(angle / 2), *(np.sin(angle / 2) * axis)])


def body_up(q: np.ndarray) -> np.ndarray:
    """World +z seen in the body frame: R(q)^T e_z."""
    w, x, y, z = q
    return np.array([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)])


def quat_from_tilt(accel_body: np.ndarray) -> np.ndarray:
    """The zero-yaw orientation whose gravity direction matches `accel_body` (at rest)."""
    ax, ay, az = accel_body
    roll = np.arctan2(ay, az)
    pitch = np.arctan2(-ax, np.hypot(ay, az))
    qy = np.array([np.cos(pitch / 2), 0.0, np.sin(pitch / 2), 0.0])
    qx = np.array([np.cos(roll / 2), np.sin(roll / 2), 0.0, 0.0])
    return quat_mul(qy, qx)


class AttitudeFilter:
    """Orientation from gyro [rad/s] and accelerometer [m/s^2], both in the body frame."""

    def __init__(self, tau_s: float = 1.0, accel_gate_g: tuple[float, float] = (0.8, 1.2)):
        # tau_s 1 s: the accelerometer of a walking robot carries step impacts of a few m/s^2
        # at 1-2 Hz; a 1 s time constant averages them while the gyro holds the fast motion.
        if tau_s <= 0:
            raise ValueError("tau_s must be positive")
        self.tau_s = tau_s
        self.accel_gate_g = accel_gate_g
        self.q = np.array([1.0, 0.0, 0.0, 0.0])
        self.initialized = False

    @property
    def quat_wxyz(self) -> np.ndarray:
        return self.q

    def reset(self, accel_body_mps2: np.ndarray | None = None) -> np.ndarray:
        """Start level (or at the tilt the accelerometer shows), yaw zero."""
        if accel_body_mps2 is None or not np.linalg.norm(accel_body_mps2) > 0:
            self.q = np.array([1.0, 0.0, 0.0, 0.0])
        else:
            self.q = quat_from_tilt(np.asarray(accel_body_mps2, dtype=float))
        self.initialized = True
        return self.q.copy()

    def update(self, gyro_radps: np.ndarray, accel_mps2: np.ndarray, dt_s: float) -> np.ndarray:
        """Advance by `dt_s` and return the new quaternion (w, x, y, z), w >= 0.

        Scalar arithmetic: the env runs this every policy step, and numpy's per-call overhead
        on 3-vectors costs more than the math."""
        gx, gy, gz = np.asarray(gyro_radps, dtype=np.float64).reshape(3).tolist()
        ax, ay, az = np.asarray(accel_mps2, dtype=np.float64).reshape(3).tolist()
        isfinite = math.isfinite
        if not (isfinite(gx) and isfinite(gy) and isfinite(gz) and isfinite(ax)
                and isfinite(ay) and isfinite(az)):
            return self.q.copy()  # a NaN sample must not poison the state
        if not self.initialized:
            return self.reset(np.array([ax, ay, az]))
        w, x, y, z = self.q.tolist()
        norm = math.sqrt(ax * ax + ay * ay + az * az)
        lo, hi = self.accel_gate_g
        if lo <= norm / STANDARD_GRAVITY_MPS2 <= hi:
            # up_meas x up_est / tau, up_est = R(q)^T e_z (body_up)
            ux, uy, uz = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
            mx, my, mz = ax / norm, ay / norm, az / norm
            k = 1.0 / self.tau_s
            gx += (my * uz - mz * uy) * k
            gy += (mz * ux - mx * uz) * k
            gz += (mx * uy - my * ux) * k
        # q <- q * exp(omega dt / 2)
        rx, ry, rz = gx * dt_s, gy * dt_s, gz * dt_s
        angle = math.sqrt(rx * rx + ry * ry + rz * rz)
        if angle < 1e-12:
            dw, dx, dy, dz = 1.0, 0.5 * rx, 0.5 * ry, 0.5 * rz
        else:
            sa = math.sin(angle / 2) / angle
            dw, dx, dy, dz = math.cos(angle / 2), sa * rx, sa * ry, sa * rz
        qw = w * dw - x * dx - y * dy - z * dz
        qx = w * dx + x * dw + y * dz - z * dy
        qy = w * dy - x * dz + y * dw + z * dx
        qz = w * dz + x * dy - y * dx + z * dw
        n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        if qw < 0:
            n = -n
        self.q = np.array([qw / n, qx / n, qy / n, qz / n])
        return self.q.copy()
