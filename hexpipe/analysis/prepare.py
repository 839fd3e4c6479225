"""From a `hexpipe.logs.RobotLog` to what compare needs: a cleaned `Trajectory` of the robot
on a uniform grid, the command schedule for the replay and the initial pose.

All repairs are described in hexpipe.analysis.cleaning and reported as `Issue`s.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hexpipe.analysis.cleaning import (
    CLOCK_OFFSET_MIN_S,
    CleanStream,
    Issue,
    choose_grid,
    clean_stream,
    derive_velocity,
    estimate_orientation,
    fill_missing_joints,
    gap_mask,
    header_clock_offset_s,
    resample,
    resample_quat,
    world_accel,
)
from hexpipe.analysis.trajectory import Trajectory
from hexpipe.errors import HexpipeError


@dataclass
class CommandSchedule:
    """Joint targets to drive the replay with, on the log's own (cleaned) timing."""

    t_s: np.ndarray  # (M,) [s] on the grid's clock
    q_rad: np.ndarray  # (M, 18)
    source: str  # "commands" (recorded targets, zero-order hold) or "positions" (linear)
    topic: str


@dataclass
class InitialPose:
    joint_pos_rad: np.ndarray  # (18,)
    quat_wxyz: np.ndarray  # (4,)
    pos_world_m: np.ndarray | None  # (3,) when the log has ground truth (sim recordings)
    lin_vel_world_mps: np.ndarray | None = None
    ang_vel_body_radps: np.ndarray | None = None
    joint_vel_radps: np.ndarray | None = None


@dataclass
class PreparedLog:
    t_s: np.ndarray  # the uniform grid [s] after the log's first joint stamp (info t_origin_ns)
    traj: Trajectory
    valid: np.ndarray  # (N,) False inside gaps
    commands: CommandSchedule
    init: InitialPose
    issues: list[Issue]
    info: dict = field(default_factory=dict)  # JSON-able summary for metrics.json["input"]
    # per joint (read times [s] on the grid's clock, positions [rad]): each distinct reading
    # at the time it was read, when the log carries per-joint read stamps (else None)
    joint_readings: list[tuple[np.ndarray, np.ndarray]] | None = None


def _rel_s(stream, origin_ns: int) -> np.ndarray:
    """Stamps [s] relative to the log's origin, exact from integer ns where the reader has them
    (epoch stamps in float seconds carry ~0.2 us of rounding)."""
    t_ns = getattr(stream, "t_ns", None)
    if t_ns is not None:
        return (np.asarray(t_ns, dtype=np.int64) - origin_ns).astype(np.float64) * 1e-9
    return np.asarray(stream.t_s, dtype=np.float64) - origin_ns * 1e-9


def _origin_ns(log) -> int:
    t_ns = getattr(log.joints, "t_ns", None)
    if t_ns is not None and len(t_ns):
        return int(np.min(t_ns))
    return round(float(np.min(log.joints.t_s)) * 1e9) if len(log.joints.t_s) else 0


def joint_readings(log, origin_ns: int) -> list[tuple[np.ndarray, np.ndarray]] | None:
    """Each joint's distinct readings at their own read times [s after origin_ns], from the
    log's per-joint read stamps (`/hexpipe/joint_read_stamps`); None when it has none.

    On the robot's round-robin bus a /joint_states message holds readings up to ~180 ms old
    (hexpipe.control.bus_model); its one header stamp is the oldest. A reading repeated in
    later messages (not read again yet) counts once."""
    offsets = log.joint_read_offsets_s() if hasattr(log, "joint_read_offsets_s") else None
    if offsets is None:
        return None
    js = log.joints
    t_ns = getattr(js, "t_ns", None)
    if t_ns is None:
        t_ns = np.round(np.asarray(js.t_s) * 1e9).astype(np.int64)
    t_ns = np.asarray(t_ns, dtype=np.int64)
    pos = np.asarray(js.position, dtype=np.float64)
    out = []
    for j in range(pos.shape[1]):
        ok = np.isfinite(offsets[:, j]) & np.isfinite(pos[:, j])
        read_ns = t_ns[ok] + np.round(offsets[ok, j] * 1e9).astype(np.int64)
        q = pos[ok, j]
        # one entry per reading: the same read time repeats while the joint waits its turn
        read_ns, first = np.unique(read_ns, return_index=True)
        if len(read_ns) < 2:
            return None
        out.append(((read_ns - origin_ns).astype(np.float64) * 1e-9, q[first]))
    return out


def resample_readings(readings: list[tuple[np.ndarray, np.ndarray]],
                      t_grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-joint readings -> (positions, velocities) on the grid: a cubic spline through each
    joint's own readings (a joint is read every ~100 ms on the round-robin bus: linear
    interpolation would cut the corners of a 1-2 Hz gait by centiradians), held at the ends."""
    from scipy.interpolate import CubicSpline

    pos = np.empty((len(t_grid), len(readings)))
    vel = np.empty_like(pos)
    for j, (t, q) in enumerate(readings):
        tg = np.clip(t_grid, t[0], t[-1])
        if len(t) >= 4:
            spline = CubicSpline(t, q)
            pos[:, j], vel[:, j] = spline(tg), spline(tg, 1)
        else:
            pos[:, j] = np.interp(tg, t, q)
            vel[:, j] = np.interp(tg, 0.5 * (t[1:] + t[:-1]), np.diff(q) / np.diff(t))
        vel[(t_grid < t[0]) | (t_grid > t[-1]), j] = 0.0
    return pos, vel


def _joint_stream(js, issues: list[Issue], origin_ns: int) -> CleanStream:
    values = {"position": js.position, "velocity": js.velocity, "effort": js.effort}
    stream = clean_stream(js.topic, _rel_s(js, origin_ns), values, issues)
    fill_missing_joints(stream, "position", issues)
    for key in ("velocity", "effort"):
        if key in stream.values and not np.isfinite(stream.values[key]).all():
            # Partial velocities/efforts are not trusted; derive / drop instead.
            issues.append(Issue(f"partial_{key}", js.topic, f"some messages lack {key}; "
                                f"{'derived from positions' if key == 'velocity' else 'dropped'}"))
            del stream.values[key]
    if "velocity" not in stream.values:
        issues.append(Issue("no_velocity", js.topic, "joint velocities derived from positions"))
        stream.values["velocity"] = derive_velocity(stream)
    return stream


def _ground_truth(log, issues: list[Issue], origin_ns: int) -> CleanStream | None:
    gt = log.ground_truth if hasattr(log, "ground_truth") else None
    if gt is None or len(gt.t_s) < 2:
        return None
    try:
        values = {"pos": gt.array("pos_world_m"), "vel": gt.array("lin_vel_world_mps")}
    except (KeyError, ValueError):
        issues.append(Issue("ground_truth", gt.topic, "unreadable (needs pos_world_m and "
                            "lin_vel_world_mps); position metrics skipped"))
        return None
    return clean_stream(gt.topic, _rel_s(gt, origin_ns), values, [])


def prepare_log(log, model_dt_s: float = 0.002, grid_hz: float | None = None,
                imu_offset_s: float | None = None) -> PreparedLog:
    """Clean and resample a RobotLog (see module docstring); raises HexpipeError when the log
    cannot support a comparison (no IMU, no overlap, too short)."""
    issues: list[Issue] = []
    if log.imu is None:
        raise HexpipeError(f"{log.path} has no IMU topic (sensor_msgs/Imu); pass --imu-topic "
                           "or record the IMU")
    origin_ns = _origin_ns(log)  # all times below: [s] after the first joint stamp
    joints = _joint_stream(log.joints, issues, origin_ns)
    cmd_raw = log.commands
    commands = None
    if cmd_raw is not None:
        commands = clean_stream(cmd_raw.topic, _rel_s(cmd_raw, origin_ns),
                                {"position": cmd_raw.position}, issues)
        fill_missing_joints(commands, "position", issues)
    imu = log.imu
    imu_stream = clean_stream(imu.topic, _rel_s(imu, origin_ns),
                              {"quat": imu.quat_wxyz, "gyro": imu.gyro, "accel": imu.accel},
                              issues)

    # Clock offsets: put the IMU (and commands) on the joint topic's clock.
    streams = getattr(log, "streams", {}) or {}
    ref_off = header_clock_offset_s(streams.get(joints.topic))
    offsets = {}
    for s in [imu_stream] + ([commands] if commands is not None else []):
        measured = header_clock_offset_s(streams.get(s.topic)) - ref_off
        shift = measured
        if s is imu_stream and imu_offset_s is not None:
            shift = float(imu_offset_s)  # user's value: the IMU clock runs this far ahead
        elif abs(measured) < CLOCK_OFFSET_MIN_S:
            shift = 0.0
        if shift:
            s.t_s = s.t_s - shift
            s.gaps = [(a - shift, b - shift) for a, b in s.gaps]
            issues.append(Issue("clock_offset", s.topic,
                                f"stamps shifted by {-shift:+.3f} s onto the clock of "
                                f"{joints.topic}"))
        offsets[s.topic] = shift  # [s] this topic's clock ran ahead of the joint clock

    gt = _ground_truth(log, issues, origin_ns)
    spans = [joints, imu_stream] + ([commands] if commands is not None else [])
    t = choose_grid([s.t_s[0] for s in spans], [s.t_s[-1] for s in spans],
                    [joints.rate_hz, imu_stream.rate_hz], model_dt_s, grid_hz)
    valid = gap_mask(t, joints.gaps) & gap_mask(t, imu_stream.gaps)

    quat_raw = imu_stream.values["quat"]
    if not np.isfinite(quat_raw).all() or np.allclose(quat_raw, 0.0):
        issues.append(Issue("no_orientation", imu.topic, "orientation estimated from gyro and "
                            "accelerometer (complementary filter; yaw drifts)"))
        quat_raw = estimate_orientation(imu_stream.t_s, imu_stream.values["gyro"],
                                        imu_stream.values["accel"])
    quat = resample_quat(imu_stream.t_s, quat_raw, t)
    gyro = resample(imu_stream.t_s, imu_stream.values["gyro"], t)
    acc_body = resample(imu_stream.t_s, imu_stream.values["accel"], t)
    acc_world = world_accel(acc_body, quat, imu.topic, issues)

    pos = vel = None
    if gt is not None:
        pos = resample(gt.t_s, gt.values["pos"], t)
        vel = resample(gt.t_s, gt.values["vel"], t)
    jp = resample(joints.t_s, joints.values["position"], t)
    jv = resample(joints.t_s, joints.values["velocity"], t)
    readings = joint_readings(log, origin_ns)
    if readings is not None:
        jp, jv = resample_readings(readings, t)
        issues.append(Issue("joint_read_stamps", joints.topic, "joint positions placed at each "
                            "joint's own read time (round-robin bus), spline-interpolated per "
                            "joint; velocities from the splines"))
    effort = joints.values.get("effort")
    jt = resample(joints.t_s, effort, t) if effort is not None else None

    if commands is not None:
        schedule = CommandSchedule(commands.t_s, commands.values["position"], "commands",
                                   commands.topic)
    else:
        issues.append(Issue("no_commands", joints.topic, "no joint command topic: the recorded "
                            "joint positions drive the replay as position targets"))
        schedule = CommandSchedule(joints.t_s, joints.values["position"], "positions",
                                   joints.topic)
    jcmd = resample(schedule.t_s, schedule.q_rad, t)

    from hexpipe.robot.spec import JETHEXA

    traj = Trajectory(t_s=t, quat_wxyz=quat, ang_vel_body_radps=gyro, pos_world_m=pos,
                      lin_vel_world_mps=vel, lin_acc_world_mps2=acc_world, joint_pos_rad=jp,
                      joint_vel_radps=jv, joint_torque_nm=jt, joint_cmd_rad=jcmd,
                      mass_kg=JETHEXA.total_mass_kg, meta={"label": "real", "source": log.path})
    init = InitialPose(joint_pos_rad=jp[0].copy(), quat_wxyz=quat[0].copy(),
                       pos_world_m=None if pos is None else pos[0].copy(),
                       lin_vel_world_mps=None if vel is None else vel[0].copy(),
                       ang_vel_body_radps=gyro[0].copy() if gt is not None else None,
                       joint_vel_radps=jv[0].copy() if gt is not None else None)
    info = {
        "path": str(log.path), "format": log.format, "joint_map": log.joint_map,
        "joints_topic": joints.topic, "imu_topic": imu.topic,
        "commands_topic": commands.topic if commands is not None else None,
        "replay_drive": schedule.source,
        "rates_hz": {joints.topic: joints.rate_hz, imu.topic: imu_stream.rate_hz,
                     **({commands.topic: commands.rate_hz} if commands is not None else {})},
        "clock_offsets_s": offsets, "grid_hz": 1.0 / float(t[1] - t[0]),
        "t_origin_ns": origin_ns, "t_start_s": float(t[0]),
        "duration_s": float(t[-1] - t[0]), "samples": len(t),
        "invalid_samples": int(np.count_nonzero(~valid)),
        "has_ground_truth": gt is not None,
        "reader_issues": list(getattr(log, "issues", []) or []),
    }
    info["joint_read_stamps"] = readings is not None
    return PreparedLog(t, traj, valid, schedule, init, issues, info, readings)
