"""Clean a robot log's raw streams and put them on one uniform time grid.

Real logs are messy; each problem is repaired here and reported as one `Issue`:

| kind             | what is done                                                             |
|------------------|--------------------------------------------------------------------------|
| out_of_order     | samples are sorted by stamp (stable)                                     |
| duplicate_stamps | samples with an equal stamp are merged, the last one logged wins         |
| gap              | interpolated across, but grid samples inside a gap are marked invalid    |
|                  | (`valid` mask) and left out of the sim-vs-real joint errors              |
| clock_offset     | a topic whose header clock runs offset from the joint topic's (measured  |
|                  | as the difference of median header-minus-log-time) is shifted onto the   |
|                  | joint clock; `imu_offset_s` overrides the estimate                       |
| no_velocity      | joint velocities are derived from positions (central differences on the  |
|                  | raw stamps, then resampled)                                              |
| gravity_in_accel | accelerometer specific force -> world acceleration with gravity removed, |
|                  | using the orientation (hexpipe.analysis.signals.remove_gravity)          |
| no_orientation   | orientation estimated from gyro + accelerometer (complementary filter)   |
| missing_joint    | a joint with a few missing values is interpolated; with none: an error   |
| rates            | each topic is resampled (linear; quaternions normalised-linear) onto the |
|                  | grid (default rate: the fastest of the joint and IMU topics, <= 200 Hz)  |
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from hexpipe.analysis.signals import GRAVITY_MPS2, derivative, quat_normalize, remove_gravity
from hexpipe.errors import HexpipeError
from hexpipe.robot.names import JOINT_NAMES

GAP_FACTOR = 3.0  # a period longer than 3x the median period is a gap (as hexpipe.logs reports)
CLOCK_OFFSET_MIN_S = 0.02  # header-clock offsets between topics below this are left alone [s]
GRAVITY_DETECT_MPS2 = 0.5 * GRAVITY_MPS2  # mean |accel| above this: gravity is in it


@dataclass
class Issue:
    """One problem found in the log and what was done about it."""

    kind: str
    topic: str
    detail: str
    count: int = 1

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class CleanStream:
    """One topic after cleaning: strictly increasing stamps [s] and the matching rows."""

    topic: str
    t_s: np.ndarray
    values: dict[str, np.ndarray]
    gaps: list[tuple[float, float]]  # (start_s, end_s) of each gap
    rate_hz: float


def clean_stream(topic: str, t_s: np.ndarray, values: dict[str, np.ndarray | None],
                 issues: list[Issue]) -> CleanStream:
    """Sort, merge duplicate stamps (last wins), find gaps; append what was found to issues."""
    t = np.asarray(t_s, dtype=np.float64)
    arrays = {k: np.asarray(v, dtype=np.float64) for k, v in values.items() if v is not None}
    finite = np.isfinite(t)
    if not np.all(finite):
        issues.append(Issue("bad_stamps", topic, "non-finite stamps dropped",
                            int(np.count_nonzero(~finite))))
        t = t[finite]
        arrays = {k: v[finite] for k, v in arrays.items()}
    steps = np.diff(t)
    backwards = int(np.count_nonzero(steps < 0))
    if backwards:
        jump = float(-steps.min())
        at = float(t[int(np.argmin(steps))])
        issues.append(Issue("out_of_order", topic, f"samples sorted by stamp; the clock jumped "
                                                   f"back up to {jump:.3f} s (at {at:.3f} s)",
                            backwards))
    order = np.argsort(t, kind="stable")
    t = t[order]
    arrays = {k: v[order] for k, v in arrays.items()}
    # Last of each run of equal stamps: the newest message for that instant.
    keep = np.ones(len(t), dtype=bool)
    keep[:-1] = np.diff(t) > 0
    dups = int(np.count_nonzero(~keep))
    if dups:
        issues.append(Issue("duplicate_stamps", topic, "merged, the last logged sample wins",
                            dups))
        t = t[keep]
        arrays = {k: v[keep] for k, v in arrays.items()}
    if len(t) < 2:
        raise HexpipeError(f"topic {topic} has {len(t)} usable sample(s) after cleaning; a "
                           "comparison needs a recording of at least a few seconds")
    dt = np.diff(t)
    period_s = float(np.median(dt))
    gap_idx = np.flatnonzero(dt > GAP_FACTOR * period_s)
    gaps = [(float(t[i]), float(t[i + 1])) for i in gap_idx]
    if gaps:
        longest = max(b - a for a, b in gaps)
        issues.append(Issue("gap", topic, f"interpolated across, excluded from joint errors; "
                                          f"longest {longest:.3f} s", len(gaps)))
    return CleanStream(topic, t, arrays, gaps, 1.0 / period_s)


def fill_missing_joints(stream: CleanStream, key: str, issues: list[Issue]) -> None:
    """Interpolate NaN entries per joint over time; a joint with no value at all is an error."""
    q = stream.values[key]
    missing = ~np.isfinite(q)
    if not missing.any():
        return
    empty = [JOINT_NAMES[j] for j in range(q.shape[1]) if missing[:, j].all()]
    if empty:
        raise HexpipeError(
            f"topic {stream.topic} has no {key} values for joint(s) {', '.join(empty[:6])}"
            f"{' ...' if len(empty) > 6 else ''}; check the joint names (--joint-map jethexa "
            "or a YAML map)")
    for j in np.flatnonzero(missing.any(axis=0)):
        ok = ~missing[:, j]
        q[~ok, j] = np.interp(stream.t_s[~ok], stream.t_s[ok], q[ok, j])
    issues.append(Issue("missing_joint", stream.topic, f"{key}: NaN values interpolated",
                        int(missing.sum())))


def resample(t_src: np.ndarray, x: np.ndarray, t_grid: np.ndarray) -> np.ndarray:
    """Linear interpolation of (M, k) rows onto grid times (clamped at the ends)."""
    x = np.asarray(x, dtype=np.float64)
    flat = x.reshape(len(x), -1)
    out = np.empty((len(t_grid), flat.shape[1]))
    for k in range(flat.shape[1]):
        out[:, k] = np.interp(t_grid, t_src, flat[:, k])
    return out.reshape((len(t_grid),) + x.shape[1:])


def resample_quat(t_src: np.ndarray, q_wxyz: np.ndarray, t_grid: np.ndarray) -> np.ndarray:
    """Normalised-linear quaternion interpolation after making the sign continuous."""
    q = quat_normalize(q_wxyz).copy()
    flips = np.einsum("ij,ij->i", q[1:], q[:-1]) < 0
    sign = np.concatenate([[1.0], np.cumprod(np.where(flips, -1.0, 1.0))])
    q *= sign[:, None]
    return quat_normalize(resample(t_src, q, t_grid))


def gap_mask(t_grid: np.ndarray, gaps: list[tuple[float, float]]) -> np.ndarray:
    """True for grid samples outside every gap."""
    valid = np.ones(len(t_grid), dtype=bool)
    for a, b in gaps:
        valid &= ~((t_grid > a) & (t_grid < b))
    return valid


def derive_velocity(stream: CleanStream, key: str = "position") -> np.ndarray:
    """Joint velocities [rad/s] from positions, central differences on the raw stamps."""
    return derivative(stream.values[key], stream.t_s)


def estimate_orientation(t_s: np.ndarray, gyro_radps: np.ndarray, accel_mps2: np.ndarray,
                         tau_s: float = 1.0) -> np.ndarray:
    """The robot's attitude filter (`hexpipe.control.attitude.AttitudeFilter`) run over a log:
    levelled from the first accelerometer sample, yaw from 0. Returns (N, 4) w, x, y, z."""
    from hexpipe.control.attitude import AttitudeFilter

    n = len(t_s)
    q = np.empty((n, 4))
    filt = AttitudeFilter(tau_s=tau_s)
    q[0] = filt.reset(accel_mps2[0])
    for k in range(1, n):
        q[k] = filt.update(gyro_radps[k - 1], accel_mps2[k], t_s[k] - t_s[k - 1])
    return q


def world_accel(accel_mps2: np.ndarray, quat_wxyz: np.ndarray, topic: str,
                issues: list[Issue]) -> np.ndarray:
    """World-frame acceleration with gravity removed, whether or not the log had it in."""
    mean_norm = float(np.mean(np.linalg.norm(accel_mps2, axis=1)))
    if mean_norm > GRAVITY_DETECT_MPS2:
        issues.append(Issue("gravity_in_accel", topic,
                            f"mean |accel| {mean_norm:.2f} m/s^2: gravity removed using the "
                            "orientation"))
        return remove_gravity(accel_mps2, quat_wxyz)
    from hexpipe.analysis.signals import quat_to_rotmat

    return np.einsum("nij,nj->ni", quat_to_rotmat(quat_wxyz), accel_mps2)


def header_clock_offset_s(report) -> float:
    """A stream's header-minus-log-time offset [s] (0 when it is stamped with log time)."""
    if report is None or getattr(report, "stamp_source", "log_time") != "header":
        return 0.0
    value = float(getattr(report, "header_minus_log_median_s", float("nan")))
    return value if np.isfinite(value) else 0.0


def choose_grid(t_starts: list[float], t_ends: list[float], rates_hz: list[float],
                model_dt_s: float, grid_hz: float | None = None) -> np.ndarray:
    """Uniform grid over the common time span, with a step that is a whole number of physics
    steps (so the replay's samples fall exactly on it)."""
    t0, t1 = max(t_starts), min(t_ends)
    if t1 - t0 <= 0:
        raise HexpipeError("the joint and IMU topics do not overlap in time (after clock "
                           "correction); pass --imu-offset-s or check the log's clocks")
    hz = grid_hz if grid_hz else float(np.clip(max(rates_hz), 10.0, 200.0))
    steps = max(1, round(1.0 / (hz * model_dt_s)))
    dt = steps * model_dt_s
    n = int(np.floor((t1 - t0) / dt + 1e-9)) + 1
    if n < 10:
        raise HexpipeError(f"the log covers only {t1 - t0:.2f} s; a comparison needs a "
                           "recording of at least a few seconds")
    return t0 + dt * np.arange(n)
