"""Locomotion metrics of one trajectory, shared by `hexpipe eval` (sim) and `hexpipe compare`.

`trajectory_metrics(traj)` returns a flat dict; a metric the trajectory cannot support (a real
log has no position, a policy-less replay no reward) is None (JSON null), never a made-up 0.

| name                    | unit    | definition                                                 |
|-------------------------|---------|------------------------------------------------------------|
| duration_s              | s       | t[-1] - t[0]                                               |
| mean_episode_reward     | -       | sum of the per-step reward over the episode                |
| mean_forward_speed      | m/s     | displacement along the start heading / duration (from     |
|                         |         | position; else the mean velocity along the heading)        |
| speed_error             | m/s     | abs(mean_forward_speed - v_tar)                            |
| speed_rms_error         | m/s     | RMS of (smoothed forward speed - v_tar) after the speed    |
|                         |         | first reaches 90 % of v_tar (None if it never does)        |
| time_to_target_speed_s  | s       | from t[0] (the command; with `eval --start standing` the   |
|                         |         | robot stands still) to the first time the forward speed,   |
|                         |         | averaged over one centred gait cycle (the CPG's phase;     |
|                         |         | without it settle_speed_window_s, 1 s, one nominal cycle), |
|                         |         | is within 10 % of v_tar and stays                          |
|                         |         | there for settle_hold_s (1 s, inside the episode); None:   |
|                         |         | never                                                      |
|                         |         | (paper Fig. 15)                                            |
| time_to_reach_target_speed_s | s  | from t[0] to the first time that cycle mean reaches        |
|                         |         | 90 % of v_tar, whatever follows: the paper's own reading   |
|                         |         | ("needs 1.2 s to accelerate to the target speed ... then   |
|                         |         | oscillate near the target speed"); None: never             |
| vertical_accel_std      | m/s^2   | std of world-z acceleration (gravity removed), low-passed  |
| exceedances_per_10s     | 1/10 s  | number of events (rising edges) where abs(vertical accel) |
|                         |         | goes above accel_threshold_mps2, per 10 s of duration      |
| roll_angular_accel_std  | rad/s^2 | std of d/dt of the low-passed body x rate                  |
| pitch_angular_accel_std | rad/s^2 | std of d/dt of the low-passed body y rate                  |
| roll_rms_rad            | rad     | RMS body roll angle                                        |
| pitch_rms_rad           | rad     | RMS body pitch angle                                       |
| max_lateral_deviation_m | m       | max abs offset from the start heading line while the       |
|                         |         | forward progress is within [0, lateral_window_m] (the     |
|                         |         | paper's 100 x 200 cm test: a 2 m long corridor)            |
| max_lateral_deviation_episode_m | m | max abs offset from the start heading line, whole episode |
| lateral_window_complete | 0/1     | 1 if the robot got past lateral_window_m (2 m) of forward  |
|                         |         | progress, so max_lateral_deviation_m covers the full 2 m   |
| mean_yaw_rate           | rad/s   | (unwrapped yaw[-1] - yaw[0]) / duration                    |
| falls                   | count   | 1 if the episode ended in a fall, else 0                   |
| cost_of_transport       | -       | mean over time of sum_j abs(tau_j * qdot_j) / (m g v),     |
|                         |         | v = mean_forward_speed (None if v <= 0 or no torque/mass)  |

Choices the paper leaves open, made here:
- "Smoothed forward speed" is the velocity along the start heading (world frame), averaged over
  a centred `speed_window_s` window (default 0.5 s, about one tripod step) so the gait's
  within-cycle surging does not trigger the 90 % crossing early.
- Time to target speed smooths over one nominal gait period instead (`settle_speed_window_s`,
  1 s = 60 cycles/min): with the 0.5 s window the stride-to-stride swing of a tripod gait on
  rough ground (more than the 10 % band) kept even the open-loop CPG from ever "staying
  within 10 %" on most episodes; the paper's robot speed is a per-stride figure. Since
  2026-12-20 the window is one *actual* gait cycle when the trajectory carries the CPG's phase
  (every sim episode): the policy's first action sets the gait rate, and the shipped low-grass
  policy walks at ~52 cycles/min (0.86 Hz), so a 1 s window left its tripod surge (1.73 Hz)
  in the mean at +-0.01-0.02 m/s and it never "stayed within 10 %" although its stride speed
  did after ~1.3 s; the open-loop CPG (1 Hz) reads the same either way. A centred
  mean of a linear ramp equals the ramp, so the smoothing moves the crossing only where the
  window straddles the ramp's end (a ramp to v_tar in 1 s: 1.05 s instead of 0.9 s).
- Vertical acceleration and body rates are low-passed at `filter_hz` (default 10 Hz,
  zero-phase Butterworth) before statistics / differentiation: the MPU6050 stack filters its
  IMU output and raw sim contact spikes would otherwise dominate every std.
- Where acceleration is missing it is derived from velocity, velocity from position.
- The start heading is the yaw of the first orientation sample.
"""

from __future__ import annotations

import math

import numpy as np

from hexpipe.analysis.signals import (
    GRAVITY_MPS2,
    cycle_average,
    derivative,
    lowpass,
    moving_average,
    quat_to_rpy,
)
from hexpipe.analysis.trajectory import Trajectory

METRIC_NAMES: tuple[str, ...] = (
    "duration_s",
    "mean_episode_reward",
    "mean_forward_speed",
    "speed_error",
    "speed_rms_error",
    "time_to_target_speed_s",
    "time_to_reach_target_speed_s",
    "vertical_accel_std",
    "exceedances_per_10s",
    "roll_angular_accel_std",
    "pitch_angular_accel_std",
    "roll_rms_rad",
    "pitch_rms_rad",
    "max_lateral_deviation_m",
    "max_lateral_deviation_episode_m",
    "lateral_window_complete",
    "mean_yaw_rate",
    "falls",
    "cost_of_transport",
)

METRIC_UNITS: dict[str, str] = {
    "duration_s": "s", "mean_episode_reward": "-", "mean_forward_speed": "m/s",
    "speed_error": "m/s", "speed_rms_error": "m/s", "time_to_target_speed_s": "s",
    "time_to_reach_target_speed_s": "s",
    "vertical_accel_std": "m/s^2", "exceedances_per_10s": "1/10s",
    "roll_angular_accel_std": "rad/s^2", "pitch_angular_accel_std": "rad/s^2",
    "roll_rms_rad": "rad", "pitch_rms_rad": "rad", "max_lateral_deviation_m": "m",
    "max_lateral_deviation_episode_m": "m", "lateral_window_complete": "0/1",
    "mean_yaw_rate": "rad/s", "falls": "count", "cost_of_transport": "-",
}


def _heading_axes(traj: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors (forward, left) in the world xy plane along the start heading."""
    yaw0 = float(quat_to_rpy(traj.quat_wxyz[:1])[0, 2])
    forward = np.array([math.cos(yaw0), math.sin(yaw0)])
    left = np.array([-math.sin(yaw0), math.cos(yaw0)])
    return forward, left


def _velocity_world(traj: Trajectory) -> np.ndarray | None:
    if traj.lin_vel_world_mps is not None:
        return traj.lin_vel_world_mps
    if traj.pos_world_m is not None:
        return derivative(traj.pos_world_m, traj.t_s)
    return None


def _acceleration_world(traj: Trajectory) -> np.ndarray | None:
    if traj.lin_acc_world_mps2 is not None:
        return traj.lin_acc_world_mps2
    vel = _velocity_world(traj)
    return None if vel is None else derivative(vel, traj.t_s)


def trajectory_signals(
    traj: Trajectory, speed_window_s: float = 0.5, filter_hz: float | None = 10.0
) -> dict[str, np.ndarray | None]:
    """Time series behind the metrics (the plots draw exactly these).

    Keys: t_s, forward_speed_mps (smoothed), vertical_accel_mps2, roll_accel_radps2,
    pitch_accel_radps2, roll_rad, pitch_rad, yaw_rad (unwrapped), forward_m, lateral_m
    (position relative to the start along / across the start heading). None where unknown.
    """
    dt_s = traj.dt_s
    t = traj.t_s
    forward, left = _heading_axes(traj)
    rpy = quat_to_rpy(traj.quat_wxyz)
    out: dict[str, np.ndarray | None] = {
        "t_s": t,
        "roll_rad": rpy[:, 0],
        "pitch_rad": rpy[:, 1],
        "yaw_rad": np.unwrap(rpy[:, 2]),
    }
    vel = _velocity_world(traj)
    if vel is not None:
        window = max(1, round(speed_window_s / dt_s))
        out["forward_speed_mps"] = moving_average(vel[:, :2] @ forward, window)
    else:
        out["forward_speed_mps"] = None
    acc = _acceleration_world(traj)
    out["vertical_accel_mps2"] = None if acc is None else lowpass(acc[:, 2], dt_s, filter_hz)
    rates = lowpass(traj.ang_vel_body_radps[:, :2], dt_s, filter_hz)
    ang_acc = derivative(rates, t)
    out["roll_accel_radps2"] = ang_acc[:, 0]
    out["pitch_accel_radps2"] = ang_acc[:, 1]
    if traj.pos_world_m is not None:
        rel = traj.pos_world_m[:, :2] - traj.pos_world_m[0, :2]
        out["forward_m"] = rel @ forward
        out["lateral_m"] = rel @ left
    else:
        out["forward_m"] = out["lateral_m"] = None
    return out


def count_exceedances(x: np.ndarray, threshold: float) -> int:
    """Number of events where abs(x) rises above threshold (a sample above at t[0] counts)."""
    above = np.abs(np.asarray(x)) > threshold
    if len(above) == 0:
        return 0
    return int(above[0]) + int(np.count_nonzero(above[1:] & ~above[:-1]))


def _none_if_nan(value: float | None) -> float | None:
    if value is None:
        return None
    value = float(value)
    return None if not math.isfinite(value) else value


def trajectory_metrics(
    traj: Trajectory,
    v_tar_mps: float = 0.1,
    accel_threshold_mps2: float = 0.5,
    lateral_window_m: float = 2.0,
    speed_window_s: float = 0.5,
    filter_hz: float | None = 10.0,
    settle_hold_s: float = 1.0,
    settle_speed_window_s: float = 1.0,
) -> dict:
    """The metric table of one trajectory (names, units and definitions: module docstring)."""
    sig = trajectory_signals(traj, speed_window_s=speed_window_s, filter_hz=filter_hz)
    t = traj.t_s
    duration_s = traj.duration_s
    m: dict = {name: None for name in METRIC_NAMES}
    m["duration_s"] = duration_s
    m["falls"] = int(bool(traj.fell))
    if traj.reward is not None:
        m["mean_episode_reward"] = float(np.sum(traj.reward))

    forward, _ = _heading_axes(traj)
    speed = sig["forward_speed_mps"]
    if traj.pos_world_m is not None:
        disp = (traj.pos_world_m[-1, :2] - traj.pos_world_m[0, :2]) @ forward
        m["mean_forward_speed"] = float(disp / duration_s)
    elif traj.lin_vel_world_mps is not None:
        m["mean_forward_speed"] = float(np.mean(traj.lin_vel_world_mps[:, :2] @ forward))
    if m["mean_forward_speed"] is not None:
        m["speed_error"] = abs(m["mean_forward_speed"] - v_tar_mps)
    if speed is not None and v_tar_mps > 0:
        reached = np.flatnonzero(speed >= 0.9 * v_tar_mps)
        if len(reached):
            k = int(reached[0])
            m["speed_rms_error"] = float(np.sqrt(np.mean((speed[k:] - v_tar_mps) ** 2)))
        vel = _velocity_world(traj)
        along = vel[:, :2] @ forward
        settle_speed = None if traj.gait_phase_rad is None else cycle_average(
            along, t, traj.gait_phase_rad)  # one actual gait cycle (the policy sets the rate)
        if settle_speed is None:  # no gait phase (a robot log): one nominal cycle
            settle_speed = moving_average(along, max(1, round(settle_speed_window_s / traj.dt_s)))
        settled = settle_index(t, settle_speed, v_tar_mps, 0.1, settle_hold_s)
        if settled is not None:
            m["time_to_target_speed_s"] = float(t[settled] - t[0])
        first = np.flatnonzero(settle_speed >= 0.9 * v_tar_mps)
        if len(first):
            m["time_to_reach_target_speed_s"] = float(t[first[0]] - t[0])

    acc_z = sig["vertical_accel_mps2"]
    if acc_z is not None:
        m["vertical_accel_std"] = float(np.std(acc_z))
        if duration_s > 0:
            m["exceedances_per_10s"] = count_exceedances(acc_z, accel_threshold_mps2) * (
                10.0 / duration_s)
    m["roll_angular_accel_std"] = float(np.std(sig["roll_accel_radps2"]))
    m["pitch_angular_accel_std"] = float(np.std(sig["pitch_accel_radps2"]))
    m["roll_rms_rad"] = float(np.sqrt(np.mean(sig["roll_rad"] ** 2)))
    m["pitch_rms_rad"] = float(np.sqrt(np.mean(sig["pitch_rad"] ** 2)))
    if duration_s > 0:
        m["mean_yaw_rate"] = float((sig["yaw_rad"][-1] - sig["yaw_rad"][0]) / duration_s)

    if sig["forward_m"] is not None:
        fwd, lat = sig["forward_m"], sig["lateral_m"]
        beyond = np.flatnonzero(fwd > lateral_window_m)
        stop = int(beyond[0]) if len(beyond) else len(fwd)
        inside = fwd[:stop] >= 0.0
        if stop > 0 and np.any(inside):
            m["max_lateral_deviation_m"] = float(np.max(np.abs(lat[:stop][inside])))
        m["max_lateral_deviation_episode_m"] = float(np.max(np.abs(lat)))
        m["lateral_window_complete"] = int(len(beyond) > 0)

    m["cost_of_transport"] = _cost_of_transport(traj, m["mean_forward_speed"])
    return {k: (_none_if_nan(v) if isinstance(v, float) else v) for k, v in m.items()}


def settle_index(t: np.ndarray, speed: np.ndarray, target: float, tol: float,
                 hold_s: float) -> int | None:
    """First index from which `speed` stays within tol * |target| of target for hold_s; None if
    never. The hold must fit in the signal: an entry into the band less than hold_s before the
    end is not a settle (it used to count, so an episode that only brushed the band in its last
    samples read as settled at t_end)."""
    inside = np.abs(speed - target) <= tol * abs(target)
    # nxt[i]: index of the first sample at or after i that is outside (n if none)
    n = len(inside)
    nxt = np.full(n + 1, n)
    for i in range(n - 1, -1, -1):
        nxt[i] = nxt[i + 1] if inside[i] else i
    for i in np.flatnonzero(inside):
        if t[nxt[i] - 1] - t[i] >= hold_s - 1e-9:
            return int(i)
    return None


def _cost_of_transport(traj: Trajectory, speed_mps: float | None) -> float | None:
    if traj.joint_torque_nm is None or not traj.mass_kg or speed_mps is None or speed_mps <= 0:
        return None
    qdot = traj.joint_vel_radps
    if qdot is None and traj.joint_pos_rad is not None:
        qdot = derivative(traj.joint_pos_rad, traj.t_s)
    if qdot is None:
        return None
    power_w = np.sum(np.abs(traj.joint_torque_nm * qdot), axis=1)  # [W] mechanical, no regen
    return float(np.mean(power_w) / (traj.mass_kg * GRAVITY_MPS2 * speed_mps))


def aggregate(metric_dicts: list[dict]) -> dict:
    """Combine per-episode metric dicts: mean and `<name>_std` over episodes, falls summed.

    Episodes where a metric is None are left out of that metric's mean (its count is
    `<name>_n` when it differs from the number of episodes). Non-metric keys are ignored.
    """
    out: dict = {"episodes": len(metric_dicts)}
    if not metric_dicts:
        return out
    names = [n for n in METRIC_NAMES if any(n in d for d in metric_dicts)]
    names += sorted({k for d in metric_dicts for k in d} - set(names))
    for name in names:
        values = [d.get(name) for d in metric_dicts]
        nums = [float(v) for v in values
                if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)]
        if name == "falls":
            out["falls"] = int(sum(nums))
            continue
        if not nums:
            if all(v is None for v in values):
                out[name] = None
            continue
        out[name] = float(np.mean(nums))
        out[f"{name}_std"] = float(np.std(nums))
        if len(nums) != len(metric_dicts):
            out[f"{name}_n"] = len(nums)
    return out
