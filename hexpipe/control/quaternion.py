"""Quaternion helpers (w, x, y, z), numpy only: shared by sim sensors, estimator, replay."""

from __future__ import annotations

import math

import numpy as np


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b."""
    aw, ax, ay, az = np.asarray(a, dtype=np.float64).tolist()
    bw, bx, by, bz = np.asarray(b, dtype=np.float64).tolist()
    return np.array([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw])


def small_rotation_quat(rotvec: np.ndarray) -> np.ndarray:
    """Unit quaternion of a rotation vector (axis * angle [rad])."""
    x, y, z = np.asarray(rotvec, dtype=np.float64).tolist()
    angle = math.sqrt(x * x + y * y + z * z)
    if angle < 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0])
    k = math.sin(angle / 2) / angle
    return np.array([math.cos(angle / 2), k * x, k * y, k * z])


def remove_yaw(quat_wxyz: np.ndarray) -> np.ndarray:
    """The heading-free part of an orientation: q = twist_z * swing, returns swing (w >= 0).

    q (w, x, y, z) is body -> world. Its twist about world z (the heading, unobservable for
    a robot without a compass: the attitude filter's yaw is the integral of a biased gyro)
    is removed; what remains is the rotation about a horizontal axis that tilts world up onto
    the body's up axis: swing = (w^2 + z^2, w x + y z, w y - x z, 0) / n. Its z component is
    always 0 and it determines, and is determined by, the gravity direction in the body frame
    (projected gravity), so the policy sees roll and pitch in 4 numbers and nothing of yaw.
    """
    w, x, y, z = np.asarray(quat_wxyz, dtype=np.float64).reshape(4).tolist()
    sw, sx, sy = w * w + z * z, w * x + y * z, w * y - x * z
    n = math.sqrt(sw * sw + sx * sx + sy * sy)
    if not n > 0:  # a zero quaternion, or upside down exactly (heading undefined)
        return np.array([1.0, 0.0, 0.0, 0.0]) if not (x * x + y * y) > 0 else np.array(
            [0.0, x, y, 0.0]) / math.sqrt(x * x + y * y)
    return np.array([sw / n, sx / n, sy / n, 0.0])


def heading_twist(quat_wxyz: np.ndarray) -> np.ndarray:
    """The heading part of an orientation: q = twist_z * swing, returns twist_z (w >= 0)."""
    w, x, y, z = np.asarray(quat_wxyz, dtype=np.float64).reshape(4).tolist()
    n = math.sqrt(w * w + z * z)
    if not n > 0:  # upside down exactly: heading undefined
        return np.array([1.0, 0.0, 0.0, 0.0])
    s = 1.0 if w >= 0 else -1.0
    return np.array([s * w / n, 0.0, 0.0, s * z / n])


def quat_conj(quat_wxyz: np.ndarray) -> np.ndarray:
    """The inverse of a unit quaternion."""
    w, x, y, z = np.asarray(quat_wxyz, dtype=np.float64).reshape(4).tolist()
    return np.array([w, -x, -y, -z])
