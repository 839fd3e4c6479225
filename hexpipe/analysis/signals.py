"""Small signal helpers (numpy + scipy.signal): filtering, derivatives, quaternion angles.

Quaternions are (w, x, y, z) and describe the body's orientation in the world: the rotation
R(q) maps body-frame vectors to world-frame vectors (MuJoCo's `framequat` convention).
"""

from __future__ import annotations

import numpy as np

GRAVITY_MPS2 = 9.81  # [m/s^2] standard gravity used to remove gravity from accelerometers


def median_dt_s(t_s: np.ndarray) -> float:
    """Median sample period of a time vector [s] (robust to the odd jittered sample)."""
    if len(t_s) < 2:
        return float("nan")
    return float(np.median(np.diff(t_s)))


def lowpass(x: np.ndarray, dt_s: float, cutoff_hz: float | None, order: int = 2) -> np.ndarray:
    """Zero-phase Butterworth low-pass along axis 0; no-op when cutoff is None or >= Nyquist.

    Zero phase (filtfilt) because analysis is offline and a phase lag would bias the
    sim-vs-real time alignment.
    """
    x = np.asarray(x, dtype=np.float64)
    if cutoff_hz is None or len(x) < 3 * (order + 1) + 1 or not np.isfinite(dt_s) or dt_s <= 0:
        return x
    nyquist_hz = 0.5 / dt_s
    if cutoff_hz >= 0.99 * nyquist_hz:
        return x
    from scipy.signal import butter, sosfiltfilt

    sos = butter(order, cutoff_hz / nyquist_hz, output="sos")
    padlen = min(3 * (2 * len(sos) + 1), len(x) - 1)
    return sosfiltfilt(sos, x, axis=0, padlen=padlen)


def moving_average(x: np.ndarray, window: int) -> np.ndarray:
    """Centred moving average along axis 0 with edge-shrinking windows (no zero padding)."""
    x = np.asarray(x, dtype=np.float64)
    if window <= 1 or len(x) == 0:
        return x.copy()
    kernel = np.ones(window)
    pad = window // 2
    flat = x.reshape(len(x), -1)
    out = np.empty_like(flat)
    counts = np.convolve(np.ones(len(x)), kernel, mode="full")[pad:pad + len(x)]
    for k in range(flat.shape[1]):
        out[:, k] = np.convolve(flat[:, k], kernel, mode="full")[pad:pad + len(x)] / counts
    return out.reshape(x.shape)


def cycle_average(x: np.ndarray, t_s: np.ndarray, phase_rad: np.ndarray) -> np.ndarray | None:
    """Centred mean of `x` (N,) over one cycle of `phase_rad` (N,) around each sample: the
    window runs from the time the phase was half a cycle behind to the time it is half a cycle
    ahead (windows shrink to the signal at its ends, as `moving_average`'s do); the integral is
    trapezoidal. None when the unwrapped phase does not advance strictly (no cycle to
    average over)."""
    x = np.asarray(x, dtype=np.float64)
    t = np.asarray(t_s, dtype=np.float64)
    ph = np.unwrap(np.asarray(phase_rad, dtype=np.float64))
    if len(x) < 2 or np.any(np.diff(ph) <= 0):
        return None
    area = np.concatenate([[0.0], np.cumsum(0.5 * (x[1:] + x[:-1]) * np.diff(t))])
    ta = np.interp(ph - np.pi, ph, t, left=t[0])
    tb = np.interp(ph + np.pi, ph, t, right=t[-1])
    return (np.interp(tb, t, area) - np.interp(ta, t, area)) / (tb - ta)


def derivative(x: np.ndarray, t_s: np.ndarray) -> np.ndarray:
    """Time derivative along axis 0 (second-order central differences, one-sided at the ends)."""
    x = np.asarray(x, dtype=np.float64)
    if len(x) < 2:
        return np.zeros_like(x)
    return np.gradient(x, np.asarray(t_s, dtype=np.float64), axis=0)


def quat_normalize(q_wxyz: np.ndarray) -> np.ndarray:
    """Unit quaternions (N, 4); zero rows become identity."""
    q = np.asarray(q_wxyz, dtype=np.float64).reshape(-1, 4)
    n = np.linalg.norm(q, axis=1, keepdims=True)
    bad = n[:, 0] < 1e-12
    q = q / np.where(n > 1e-12, n, 1.0)
    q[bad] = (1.0, 0.0, 0.0, 0.0)
    return q


def quat_to_rotmat(q_wxyz: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) mapping body-frame vectors to world frame."""
    w, x, y, z = quat_normalize(q_wxyz).T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], axis=1)


def quat_to_rpy(q_wxyz: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (N, 3) [rad], ZYX Tait-Bryan angles of the body in the world."""
    w, x, y, z = quat_normalize(q_wxyz).T
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=1)


def yaw_to_quat(yaw_rad: np.ndarray) -> np.ndarray:
    """Quaternions (N, 4) of a pure rotation about world z (handy for tests and initial poses)."""
    yaw = np.atleast_1d(np.asarray(yaw_rad, dtype=np.float64))
    return np.stack([np.cos(yaw / 2), 0 * yaw, 0 * yaw, np.sin(yaw / 2)], axis=1)


def remove_gravity(acc_body_mps2: np.ndarray, q_wxyz: np.ndarray) -> np.ndarray:
    """World-frame linear acceleration [m/s^2] from accelerometer specific force (body frame).

    An accelerometer measures f = R^T (a - g) with g = (0, 0, -9.81), so a = R f + g: a
    level robot at rest reads f = (0, 0, +9.81) and gives a = 0.
    """
    rot = quat_to_rotmat(q_wxyz)
    acc_world = np.einsum("nij,nj->ni", rot, np.asarray(acc_body_mps2, dtype=np.float64))
    acc_world[:, 2] -= GRAVITY_MPS2
    return acc_world
