"""read_log: any robot log -> RobotLog (hexpipe MCAP, ROS 2 MCAP / bag directory, ROS 1 bag).

Topics are picked by message type unless given: joints = the JointState topic named
`joint_states`, commands = the one named `joint_commands` (or `*command*`), IMU = `/imu`, else
one with `filtered` in its name, else the busiest Imu topic. Joint names are mapped with
`joint_map` ('hexpipe', 'jethexa', a YAML path) or detected from the names found.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hexpipe.errors import HexpipeError
from hexpipe.logs.joint_maps import JointMap, detect_joint_map, load_joint_map
from hexpipe.logs.log_files import detect_format
from hexpipe.logs.log_sources import McapSource, RosbagsSource, open_source
from hexpipe.logs.robot_log import ImuStream, JointStream, JsonStream, RobotLog, TopicInfo
from hexpipe.logs.ros2_messages import IMU_TYPE, JOINT_STATE_TYPE
from hexpipe.logs.stream_checks import check_stream, stream_issues
from hexpipe.robot.names import JOINT_NAMES

GRAVITY = 9.80665  # [m/s^2]


@dataclass
class _Collected:
    """Raw per-topic message fields, in log order."""

    log_ns: list[int] = field(default_factory=list)
    header_ns: list[int] = field(default_factory=list)
    messages: list[Any] = field(default_factory=list)


def _topic_list(topics: dict[str, TopicInfo]) -> str:
    return ", ".join(f"{t} ({i.msgtype or '?'}, {i.count})" for t, i in sorted(topics.items())) \
        or "none"


def _check_topic(topics: dict[str, TopicInfo], topic: str, msgtype: str, option: str) -> str:
    info = topics.get(topic)
    if info is None:
        raise HexpipeError(f"{option} {topic} is not in the log; topics found: "
                           f"{_topic_list(topics)}")
    if info.msgtype != msgtype:
        raise HexpipeError(f"{option} {topic} has type {info.msgtype}, not {msgtype}")
    return topic


def _pick_topics(topics: dict[str, TopicInfo], joints: str | None, commands: str | None,
                 imu: str | None) -> tuple[str, str | None, str | None, list[str]]:
    notes: list[str] = []
    joint_topics = sorted(t for t, i in topics.items() if i.msgtype == JOINT_STATE_TYPE)
    imu_topics = sorted(t for t, i in topics.items() if i.msgtype == IMU_TYPE)
    if joints is not None:
        joints = _check_topic(topics, joints, JOINT_STATE_TYPE, "--joints-topic")
    if commands is not None:
        commands = _check_topic(topics, commands, JOINT_STATE_TYPE, "--commands-topic")
    if imu is not None:
        imu = _check_topic(topics, imu, IMU_TYPE, "--imu-topic")
    if commands is None:
        named = [t for t in joint_topics if "command" in t.rsplit("/", 1)[-1] and t != joints]
        commands = min(named, key=lambda t: (t != "/joint_commands", t)) if named else None
    if joints is None:
        if not joint_topics:
            raise HexpipeError(f"no {JOINT_STATE_TYPE} topic in the log; topics found: "
                               f"{_topic_list(topics)}; pass --joints-topic if the joints are "
                               "under another type")
        candidates = [t for t in joint_topics if t != commands]
        named = [t for t in candidates if t.rstrip("/").endswith("joint_states")]
        if named:
            joints = min(named, key=lambda t: (t != "/joint_states", -topics[t].count, t))
        elif len(candidates) == 1:
            joints = candidates[0]
        else:
            raise HexpipeError(f"cannot tell which JointState topic holds the measured joints "
                               f"({', '.join(joint_topics)}); pass --joints-topic")
        if len(candidates) > 1:
            notes.append(f"several JointState topics ({', '.join(joint_topics)}); using {joints} "
                         "as joints")
    if imu is None and imu_topics:
        imu = min(imu_topics, key=lambda t: (t != "/imu", "filtered" not in t,
                                             -topics[t].count, t))
        if len(imu_topics) > 1:
            notes.append(f"several Imu topics ({', '.join(imu_topics)}); using {imu}")
    return joints, commands, imu, notes


def _header_ns(msg: Any) -> int:
    stamp = msg.header.stamp
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _collect(source: McapSource | RosbagsSource, ros_topics: set[str],
             json_topics: set[str]) -> dict[str, _Collected]:
    collected = {t: _Collected() for t in ros_topics | json_topics}
    for topic, log_ns, msg in source.messages(ros_topics | json_topics):
        entry = collected[topic]
        entry.log_ns.append(log_ns)
        entry.messages.append(msg)
        if topic in ros_topics:
            entry.header_ns.append(_header_ns(msg))
    return collected


def _joint_stream(topic: str, raw: _Collected, joint_map: JointMap, t_ns: np.ndarray,
                  issues: list[str], role: str) -> JointStream:
    n = len(raw.messages)
    position = np.full((n, len(JOINT_NAMES)), np.nan)
    velocity = np.full_like(position, np.nan)
    effort = np.full_like(position, np.nan)
    has_velocity = has_effort = bad_length = 0
    layouts: dict[tuple[str, ...], tuple] = {}
    seen: dict[str, None] = {}
    mapped = np.zeros(len(JOINT_NAMES), dtype=bool)  # joints whose names the log carries
    for i, msg in enumerate(raw.messages):
        names = tuple(msg.name)
        layout = layouts.get(names)
        if layout is None:
            layout = layouts[names] = joint_map.layout(names)
            seen.update(dict.fromkeys(names))
        src, dst, sign, offset = layout
        mapped[dst] = True
        pos = np.asarray(msg.position, dtype=float)
        if len(pos) != len(names):
            bad_length += 1
            continue
        position[i, dst] = sign * pos[src] + offset
        vel = np.asarray(msg.velocity, dtype=float)
        if len(vel) == len(names):
            velocity[i, dst] = sign * vel[src]
            has_velocity += 1
        eff = np.asarray(msg.effort, dtype=float)
        if len(eff) == len(names):
            effort[i, dst] = sign * eff[src]
            has_effort += 1
    name = f"{role} ({topic})"
    if bad_length:
        issues.append(f"{name}: {bad_length} messages whose position count differs from their "
                      "name count (left NaN)")
    for label, count in (("velocities", has_velocity), ("efforts", has_effort)):
        if count == 0 and role == "joints":  # commands rarely carry them: not worth a line
            issues.append(f"{name} has no {label}")
        elif 0 < count < n:
            issues.append(f"{name}: {label} in only {count} of {n} messages")
    nan_in_log = [JOINT_NAMES[j] for j in range(len(JOINT_NAMES))
                  if mapped[j] and n and np.all(np.isnan(position[:, j]))]
    if nan_in_log and not bad_length:
        raise HexpipeError(
            f"{role} ({topic}): the log holds NaN (no number) for joint(s) "
            f"{', '.join(nan_in_log[:6])}{' ...' if len(nan_in_log) > 6 else ''} in every "
            "message: the names match, the values are missing (a servo readback or recorder "
            "fault); record again or drop those joints")
    missing = [JOINT_NAMES[j] for j in range(len(JOINT_NAMES)) if np.all(np.isnan(position[:, j]))]
    if missing and n:
        issues.append(f"{name}: joints never present (NaN): {', '.join(missing)}")
    partial = int(np.count_nonzero(np.any(np.isnan(position), axis=1))) - (n if missing else 0)
    if not missing and partial > 0:
        issues.append(f"{name}: {partial} messages lack some joints (NaN there)")
    ignored = [s for s in seen if s not in joint_map.targets]
    if ignored:
        issues.append(f"{name}: ignored joints not in map {joint_map.name}: {', '.join(ignored)}")
    return JointStream(topic, t_ns, position, velocity if has_velocity else None,
                       effort if has_effort else None, tuple(seen))


def _imu_stream(topic: str, raw: _Collected, t_ns: np.ndarray, issues: list[str]) -> ImuStream:
    n = len(raw.messages)
    quat = np.full((n, 4), np.nan)
    gyro = np.zeros((n, 3))
    accel = np.zeros((n, 3))
    for i, msg in enumerate(raw.messages):
        o = msg.orientation
        if msg.orientation_covariance[0] != -1.0:
            quat[i] = (o.w, o.x, o.y, o.z)
        v = msg.angular_velocity
        gyro[i] = (v.x, v.y, v.z)
        a = msg.linear_acceleration
        accel[i] = (a.x, a.y, a.z)
    name = f"imu ({topic})"
    no_orientation = int(np.count_nonzero(np.isnan(quat[:, 0])))
    if no_orientation:
        issues.append(f"{name}: {no_orientation} of {n} messages have no orientation "
                      "(covariance[0] = -1); quat_wxyz is NaN there")
    norm_mean = float(np.mean(np.linalg.norm(accel, axis=1))) if n else float("nan")
    if abs(norm_mean - GRAVITY) < 2.0:
        issues.append(f"{name}: acceleration includes gravity (mean |a| = {norm_mean:.2f} m/s^2); "
                      "remove it before comparing with body acceleration")
    elif norm_mean < 2.0:
        issues.append(f"{name}: acceleration seems gravity-free (mean |a| = {norm_mean:.2f} "
                      "m/s^2)")
    frame_id = raw.messages[0].header.frame_id if n else ""
    return ImuStream(topic, t_ns, quat, gyro, accel, frame_id, norm_mean)


def read_log(
    path: str | Path,
    joints_topic: str | None = None,
    commands_topic: str | None = None,
    imu_topic: str | None = None,
    joint_map: str | Path | None = None,
) -> RobotLog:
    """Read a robot log into a RobotLog (see hexpipe.logs.robot_log for the layout).

    Args:
        path: a .mcap file, a ROS 1 .bag, or a ROS 2 bag directory.
        joints_topic / commands_topic / imu_topic: override the automatic topic choice.
        joint_map: 'hexpipe', 'jethexa' or a YAML map; None detects it from the names.

    Raises HexpipeError (one line, what was found and what to do) for logs it cannot use.
    """
    path = Path(path)
    fmt = detect_format(path)
    source = open_source(path, fmt)
    try:
        topics = source.topics
        joints, commands, imu, issues = _pick_topics(topics, joints_topic, commands_topic,
                                                     imu_topic)
        json_topics = {t for t in topics if source.is_json(t)}
        ros_topics = {t for t in (joints, commands, imu) if t}
        raw = _collect(source, ros_topics, json_topics)
        metadata = source.metadata()
    finally:
        source.close()
    if not raw[joints].messages:
        raise HexpipeError(f"{joints} in {path} has no messages; topics found: "
                           f"{_topic_list(topics)}")
    if joint_map is not None:
        jmap = load_joint_map(joint_map)
        for topic in (joints, commands):
            if topic and not jmap.covers({n for m in raw[topic].messages for n in m.name})[0]:
                raise HexpipeError(f"joint map {jmap.name} knows none of the joint names on "
                                   f"{topic}; check --joint-map")
    else:
        names = {n for t in (joints, commands) if t for m in raw[t].messages for n in m.name}
        jmap = detect_joint_map(names, joints if not commands else f"{joints}/{commands}")
    if jmap.name == "jethexa":
        issues.append("joint names follow the JetHexa ROS stack, whose joint_states publishes "
                      "the commanded angles (not servo readback), at about 10 Hz")

    streams = {}
    stamps: dict[str, np.ndarray] = {}
    for role, topic in (("joints", joints), ("commands", commands), ("imu", imu)):
        if topic is None:
            continue
        entry = raw[topic]
        t_ns, report = check_stream(topic, topics[topic].msgtype, np.array(entry.header_ns,
                                   dtype=np.int64), np.array(entry.log_ns, dtype=np.int64))
        streams[topic], stamps[topic] = report, t_ns
        issues.extend(stream_issues(role, report))
    json_streams = {}
    for topic in sorted(json_topics):
        entry = raw[topic]
        t_ns, report = check_stream(topic, topics[topic].msgtype, None,
                                   np.array(entry.log_ns, dtype=np.int64))
        report.stamp_note = "JSON messages use their log time"
        streams[topic] = report
        issues.extend(i for i in stream_issues(topic, report) if "using log time" not in i)
        json_streams[topic] = JsonStream(topic, t_ns, entry.messages)

    joint_stream = _joint_stream(joints, raw[joints], jmap, stamps[joints], issues, "joints")
    command_stream = (_joint_stream(commands, raw[commands], jmap, stamps[commands], issues,
                                    "commands") if commands else None)
    if commands is None:
        issues.append("no joint command topic in the log")
    imu_stream = _imu_stream(imu, raw[imu], stamps[imu], issues) if imu else None
    if imu is None:
        issues.append("no sensor_msgs/msg/Imu topic in the log")
    return RobotLog(path=str(path), format=fmt, joint_map=jmap.name, joints=joint_stream,
                    commands=command_stream, imu=imu_stream, json=json_streams,
                    metadata=metadata, streams=streams, topics=dict(topics), issues=issues)
