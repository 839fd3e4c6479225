"""RobotLog: one uniform structure for any robot log hexpipe reads (MCAP, ROS 1/2 bags).

Stamps are raw, `t_ns` exact [ns] and `t_s` [s] (float64: about 0.2 us resolution at epoch
times), on the log's own clock (epoch for a real robot, sim time for sim),
in the order the messages were logged; see `streams[topic]` for which stamp source was used and
for duplicates, out-of-order stamps and gaps. Joint arrays are (N, 18) in hexpipe order
(hexpipe.robot.names.JOINT_NAMES), NaN where a message lacked that joint.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hexpipe.logs import topics as hexpipe_topics
from hexpipe.logs.stream_checks import StreamReport
from hexpipe.robot.names import JOINT_NAMES


class _Stamped:
    t_ns: np.ndarray

    @property
    def t_s(self) -> np.ndarray:
        """Stamps [s] as float64."""
        return self.t_ns * 1e-9


@dataclass
class JointStream(_Stamped):
    """JointState messages mapped to hexpipe joints."""

    topic: str
    t_ns: np.ndarray  # (N,) int64 [ns]
    position: np.ndarray  # (N, 18) [rad]
    velocity: np.ndarray | None  # (N, 18) [rad/s]; None when no message had velocities
    effort: np.ndarray | None  # (N, 18) [N*m]; None when no message had efforts
    source_names: tuple[str, ...]  # every joint name seen on the topic, in first-seen order


@dataclass
class ImuStream(_Stamped):
    """sensor_msgs/Imu messages; accel as the sensor reported it (gravity not removed)."""

    topic: str
    t_ns: np.ndarray  # (N,) int64 [ns]
    quat_wxyz: np.ndarray  # (N, 4), NaN rows where the message had no orientation
    gyro: np.ndarray  # (N, 3) [rad/s]
    accel: np.ndarray  # (N, 3) [m/s^2]
    frame_id: str
    accel_norm_mean: float  # [m/s^2]; about 9.8 when gravity is in it


@dataclass
class JsonStream(_Stamped):
    """A JSON topic (hexpipe's /hexpipe/*): one dict per message."""

    topic: str
    t_ns: np.ndarray  # (N,) int64 [ns] (log time)
    messages: list[dict[str, Any]]

    def array(self, key: str) -> np.ndarray:
        """Stack field `key` of every message into an array (None -> NaN), shape (N, ...)."""
        missing = [i for i, m in enumerate(self.messages) if key not in m]
        if missing:
            raise KeyError(f"{self.topic}: {len(missing)} messages lack field {key!r}")
        values = [m[key] for m in self.messages]
        return np.array(values, dtype=float) if values else np.zeros(0)


@dataclass
class TopicInfo:
    topic: str
    msgtype: str
    count: int


@dataclass
class RobotLog:
    """Everything hexpipe takes out of one log; `issues` lists what looked wrong."""

    path: str
    format: str  # "mcap", "ros1-bag", "ros2-bag"
    joint_map: str  # "hexpipe", "jethexa" or the YAML path
    joints: JointStream  # measured (for JetHexa ROS logs: the published joint_states)
    commands: JointStream | None
    imu: ImuStream | None
    json: dict[str, JsonStream] = field(default_factory=dict)
    metadata: dict[str, dict[str, Any]] = field(default_factory=dict)
    streams: dict[str, StreamReport] = field(default_factory=dict)  # by topic
    topics: dict[str, TopicInfo] = field(default_factory=dict)  # every topic in the file
    issues: list[str] = field(default_factory=list)
    joint_names: tuple[str, ...] = JOINT_NAMES

    @property
    def observation(self) -> JsonStream | None:
        return self.json.get(hexpipe_topics.OBSERVATION)

    @property
    def action(self) -> JsonStream | None:
        return self.json.get(hexpipe_topics.ACTION)

    @property
    def ground_truth(self) -> JsonStream | None:
        return self.json.get(hexpipe_topics.GROUND_TRUTH)

    def joint_read_offsets_s(self) -> np.ndarray | None:
        """(N, 18) read time of each joint of each `joints` message minus its stamp [s], from
        `/hexpipe/joint_read_stamps` (NaN: never read, or no stamps message for it); None when
        the log has no such channel (every joint read at its message's stamp)."""
        rs = self.json.get(hexpipe_topics.JOINT_READ_STAMPS)
        if rs is None or not len(rs.t_ns) or self.joints.topic != hexpipe_topics.JOINT_STATES:
            return None
        out = np.full((len(self.joints.t_ns), len(JOINT_NAMES)), np.nan)
        offsets = np.full((len(rs.messages), len(JOINT_NAMES)), np.nan)
        for i, m in enumerate(rs.messages):
            v = m.get("read_offset_s")
            if isinstance(v, list) and len(v) == len(JOINT_NAMES):
                offsets[i] = [np.nan if x is None else float(x) for x in v]
        # Pair by stamp (the loop writes both with the same one), the n-th of equal stamps
        # with the n-th: the oldest reading, hence the header stamp, can repeat for a few ticks.
        def keyed(t_ns) -> list[tuple[int, int]]:
            seen: dict[int, int] = {}
            keys = []
            for t in np.asarray(t_ns, dtype=np.int64).tolist():
                seen[t] = seen.get(t, -1) + 1
                keys.append((t, seen[t]))
            return keys

        where = {k: i for i, k in enumerate(keyed(rs.t_ns))}
        for i, k in enumerate(keyed(self.joints.t_ns)):
            m = where.get(k)
            if m is not None:
                out[i] = offsets[m]
        return out

    def summary(self) -> dict[str, Any]:
        """JSON-able overview: topics used, their timing reports, issues, metadata names."""
        return {
            "path": self.path, "format": self.format, "joint_map": self.joint_map,
            "joints_topic": self.joints.topic,
            "commands_topic": self.commands.topic if self.commands else None,
            "imu_topic": self.imu.topic if self.imu else None,
            "json_topics": sorted(self.json),
            "streams": {t: r.to_dict() for t, r in self.streams.items()},
            "metadata": sorted(self.metadata), "issues": list(self.issues),
        }
