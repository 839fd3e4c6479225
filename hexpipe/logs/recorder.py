"""McapRecorder: crash-safe MCAP recording of a hexpipe run, readable by ROS 2 tools.

What goes in (see hexpipe.logs.topics):
- `/joint_states`, `/joint_commands`: sensor_msgs/msg/JointState (ros2msg schema, CDR), the 18
  joints by hexpipe name; `/imu`: sensor_msgs/msg/Imu, acceleration with gravity in it.
- `/hexpipe/*`: JSON messages, each channel with a real `jsonschema` Schema record describing
  its fields (hexpipe.logs.json_schemas: given, or inferred from the first message), so
  Foxglove types them. rosbags 0.11 (and `rosbags-convert`) cannot read a file holding a
  jsonschema record (KeyError in its MCAP reader): `hexpipe export-log --to ros1|ros2` converts
  a whole recording (JSON topics as std_msgs/msg/String). `embed_json_schemas=False` writes the
  old schemaless channels (schema in the channel metadata) that rosbags reads directly.
- `/hexpipe/joint_read_stamps` (JSON, written by the control loop beside every `/joint_states`
  message, same stamp): each joint's own read time as `read_offset_s` from the message's header
  stamp (the oldest reading). The robot's bus reads a few joints a tick (round-robin), so a
  JointState's single header stamp cannot say when each value was read; logs without the
  channel (older recordings, foreign logs) mean "all joints at the header stamp".
- The robot model (`robot_model=True`): `/robot_description` (std_msgs/msg/String, the URDF of
  hexpipe.robot.urdf, once), `/tf_static` (feet, IMU; once) and `/tf` (tf2_msgs/msg/TFMessage,
  every joint from each `/joint_states` message; in sim also world -> base_link from
  `/hexpipe/ground_truth`), so Foxglove's 3D panel shows the robot.
- Times: every stamp is shifted by `time_offset_ns` (the runtime passes Unix time minus its
  monotonic clock on the robot, so log times are Unix ns; the sim keeps simulation time).
- Run metadata (policy sha256, config, backend, physical parameters) as MCAP metadata records;
  non-string values are JSON-encoded (hexpipe.logs.metadata_codec).

Crash safety: messages go into small chunks (`chunk_size` bytes or `chunk_period_s` of wall
time, whichever comes first); each finished chunk is written and flushed to the OS at once, so
a SIGKILL loses at most the chunk in progress. `hexpipe recover` rebuilds an indexed file from
the complete chunks. `fsync=True` also survives power loss (costs a disk sync per chunk).
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from mcap.writer import CompressionType, Writer

from hexpipe import jsonio
from hexpipe.logs import json_schemas, topics
from hexpipe.logs.metadata_codec import encode_metadata, to_jsonable
from hexpipe.logs.ros2_messages import (
    IMU_MSGDEF,
    IMU_TYPE,
    JOINT_STATE_MSGDEF,
    JOINT_STATE_TYPE,
    STRING_MSGDEF,
    STRING_TYPE,
    TF_MESSAGE_MSGDEF,
    TF_MESSAGE_TYPE,
    TfEncoder,
    encode_imu,
    encode_joint_state,
    encode_string,
    encode_tf_message,
)
from hexpipe.robot.names import JOINT_NAMES

RUN_METADATA_NAME = "hexpipe.run"
LIBRARY_NAME = "hexpipe"
# Bytes a Message record adds to its payload (opcode, length, channel, sequence, two times).
_MESSAGE_OVERHEAD_BYTES = 1 + 8 + 2 + 4 + 8 + 8


def _json_dumps(obj: Any) -> bytes:
    """Compact JSON; non-finite floats become null (JSON has no NaN; Foxglove rejects it)."""
    try:
        return jsonio.dumps(obj, separators=(",", ":"), allow_nan=False, default=to_jsonable).encode()
    except ValueError:
        return jsonio.dumps(_finite_or_none(obj), separators=(",", ":"), allow_nan=False).encode()


def _finite_or_none(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite_or_none(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _finite_or_none(obj.tolist())
    if isinstance(obj, (float, np.floating)):
        return float(obj) if np.isfinite(obj) else None
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


class McapRecorder:
    """Write one run to an MCAP file; use as a context manager.

    Args:
        path: output file (its folder must exist).
        metadata: the run's metadata record (`hexpipe.run`): policy sha256, config, backend,
            physical parameters in sim, ...; values may be any JSON-able data.
        chunk_size: finish a chunk once it holds this many bytes (uncompressed) [bytes].
        chunk_period_s: ... or once it is this old in wall time [s]: bounds what a kill loses.
        compression: "zstd", "lz4" or "none".
        fsync: os.fsync after every chunk (power-loss safety; slower).
        embed_json_schemas: write jsonschema Schema records (see module docstring).
        json_schemas: JSON Schema per hexpipe topic (default: inferred from the first message).
        robot_model: write /robot_description, /tf_static and /tf (see module docstring).
        time_offset_ns: added to every stamp and log time [ns].

    Timestamps: `stamp_ns` is the sample time [ns] (header stamp of ROS messages); it is also
    the MCAP log time unless `log_time_ns` is given.
    """

    def __init__(
        self,
        path: str | Path,
        metadata: dict[str, Any] | None = None,
        chunk_size: int = 64 * 1024,
        chunk_period_s: float = 0.5,
        compression: str = "zstd",
        fsync: bool = False,
        embed_json_schemas: bool = True,
        json_schemas: dict[str, dict] | None = None,
        robot_model: bool = True,
        time_offset_ns: int = 0,
    ) -> None:
        compressions = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                        "none": CompressionType.NONE}
        if compression not in compressions:
            raise ValueError(f"compression must be one of {sorted(compressions)}, "
                             f"not {compression!r}")
        if chunk_size <= 0 or chunk_period_s <= 0:
            raise ValueError("chunk_size and chunk_period_s must be positive")
        self.path = Path(path)
        self.chunk_size = int(chunk_size)
        self.chunk_period_s = float(chunk_period_s)
        self._fsync = fsync
        self._embed_json_schemas = embed_json_schemas
        self._json_schemas = dict(json_schemas or {})
        self._time_offset_ns = int(time_offset_ns)
        self._tf_model = None
        self._robot_model_pending = robot_model
        if robot_model:
            from hexpipe.robot.urdf import TransformModel

            self._tf_model = TransformModel()
            self._tf_encoder = TfEncoder(self._tf_model.frames())
        self._file = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        # The inner writer's own size cut is only a backstop: we cut chunks ourselves (by size
        # and age) so that every finished chunk is flushed to the OS immediately.
        self._writer = Writer(self._file, chunk_size=2 * self.chunk_size + (1 << 20),
                              compression=compressions[compression])
        self._writer.start(profile="ros2", library=LIBRARY_NAME)
        self._ros_schema_ids: dict[str, int] = {}
        self._channel_ids: dict[str, int] = {}
        self._sequence: dict[int, int] = {}
        self._chunk_bytes = 0
        self._chunk_started_s: float | None = None
        self.message_count = 0
        self.chunk_count = 0
        self._closed = False
        run = {"recorder": LIBRARY_NAME, "start_time_unix_ns": time.time_ns(),
               "chunk_size": self.chunk_size, "chunk_period_s": self.chunk_period_s}
        run.update(metadata or {})
        self.add_metadata(RUN_METADATA_NAME, run)

    # -- public API -----------------------------------------------------------------------

    def write_joint_state(
        self,
        topic: str,
        stamp_ns: int,
        names: Sequence[str],
        position: Sequence[float] | np.ndarray,
        velocity: Sequence[float] | np.ndarray | None = None,
        effort: Sequence[float] | np.ndarray | None = None,
        log_time_ns: int | None = None,
    ) -> None:
        """One sensor_msgs/msg/JointState: position [rad], velocity [rad/s], effort [N*m]."""
        if len(position) != len(names):
            raise ValueError(f"{len(names)} joint names but {len(position)} positions")
        data = encode_joint_state(stamp_ns + self._time_offset_ns, names, np.asarray(position, dtype=float),
                                  None if velocity is None else np.asarray(velocity, dtype=float),
                                  None if effort is None else np.asarray(effort, dtype=float))
        channel = self._ros_channel(topic, JOINT_STATE_TYPE, JOINT_STATE_MSGDEF)
        self._add(channel, stamp_ns, data, log_time_ns)
        if (self._tf_model is not None and topic == topics.JOINT_STATES
                and set(names) == set(JOINT_NAMES)):
            order = None if tuple(names) == JOINT_NAMES else [list(names).index(n)
                                                                for n in JOINT_NAMES]
            q = np.asarray(position, dtype=float)
            xyz, quat = self._tf_model.arrays(q if order is None else q[order])
            self._add(self._ros_channel(topics.TF, TF_MESSAGE_TYPE, TF_MESSAGE_MSGDEF), stamp_ns,
                      self._tf_encoder.encode(stamp_ns + self._time_offset_ns, xyz, quat),
                      log_time_ns)

    def write_imu(
        self,
        stamp_ns: int,
        quat_wxyz: Sequence[float] | np.ndarray | None,
        gyro: Sequence[float] | np.ndarray,
        accel: Sequence[float] | np.ndarray,
        frame_id: str = "imu",
        topic: str = topics.IMU,
        log_time_ns: int | None = None,
    ) -> None:
        """One sensor_msgs/msg/Imu: quaternion (w, x, y, z) or None, gyro [rad/s], accel
        [m/s^2] including gravity (as the sensor reports it)."""
        data = encode_imu(stamp_ns + self._time_offset_ns, None if quat_wxyz is None else np.asarray(quat_wxyz),
                          np.asarray(gyro), np.asarray(accel), frame_id)
        channel = self._ros_channel(topic, IMU_TYPE, IMU_MSGDEF)
        self._add(channel, stamp_ns, data, log_time_ns)

    def write_json(self, topic: str, stamp_ns: int, obj: dict[str, Any],
                   log_time_ns: int | None = None) -> None:
        """One JSON message (a dict; numpy arrays allowed; NaN/inf are stored as null)."""
        data = _json_dumps(obj)
        self._add(self._json_channel(topic, data), stamp_ns, data, log_time_ns)
        if (self._tf_model is not None and topic == topics.GROUND_TRUTH
                and "pos_world_m" in obj and "quat_wxyz" in obj):
            # sim: where the torso is in the world, so Foxglove's 3D panel shows it walk
            w, x, y, z = (float(v) for v in obj["quat_wxyz"])
            tf = [("world", "base_link", [float(v) for v in obj["pos_world_m"]],
                   np.array([x, y, z, w]))]
            self._add(self._ros_channel(topics.TF, TF_MESSAGE_TYPE, TF_MESSAGE_MSGDEF), stamp_ns,
                      encode_tf_message(stamp_ns + self._time_offset_ns, tf), log_time_ns)

    def add_metadata(self, name: str, values: dict[str, Any]) -> None:
        """One MCAP metadata record (written and flushed at once, outside any chunk)."""
        self._check_open()
        self._writer.add_metadata(name, encode_metadata(values))
        self._file.flush()

    def flush(self) -> None:
        """Finish the chunk in progress and hand it to the OS (fsync too if asked)."""
        self._check_open()
        self._writer.flush()
        if self._chunk_bytes:
            self.chunk_count += 1
        self._chunk_bytes = 0
        self._chunk_started_s = None
        if self._fsync:
            os.fsync(self._file.fileno())

    def close(self) -> None:
        """Write the last chunk, the summary and the indexes; the file is then complete."""
        if self._closed:
            return
        if self._chunk_bytes:
            self.chunk_count += 1
        self._writer.finish()
        self._file.flush()
        if self._fsync:
            os.fsync(self._file.fileno())
        self._file.close()
        self._closed = True

    def __enter__(self) -> McapRecorder:  # noqa: PYI034 - py3.10 has no typing.Self
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    # -- internals ------------------------------------------------------------------------

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError(f"McapRecorder for {self.path} is already closed")

    def _ros_channel(self, topic: str, msgtype: str, msgdef: str) -> int:
        channel = self._channel_ids.get(topic)
        if channel is not None:
            return channel
        schema_id = self._ros_schema_ids.get(msgtype)
        if schema_id is None:
            schema_id = self._writer.register_schema(msgtype, "ros2msg", msgdef.encode())
            self._ros_schema_ids[msgtype] = schema_id
        return self._register_channel(topic, "cdr", schema_id, {})

    def _json_channel(self, topic: str, first_message: bytes) -> int:
        channel = self._channel_ids.get(topic)
        if channel is not None:
            return channel
        schema = self._json_schemas.get(topic)
        if schema is None:
            schema = json_schemas.infer(topic, json.loads(first_message))
        schema_text = jsonio.dumps(schema)
        if self._embed_json_schemas:
            name = "hexpipe" + topic.replace("/hexpipe", "", 1).replace("/", ".")
            schema_id = self._writer.register_schema(name, "jsonschema", schema_text.encode())
            return self._register_channel(topic, "json", schema_id, {})
        return self._register_channel(topic, "json", 0, {"jsonschema": schema_text})

    def _register_channel(self, topic: str, encoding: str, schema_id: int,
                          metadata: dict[str, str]) -> int:
        self._check_open()
        channel = self._writer.register_channel(topic, encoding, schema_id, metadata)
        self._channel_ids[topic] = channel
        self._sequence[channel] = 0
        return channel

    def _write_robot_model(self, stamp_ns: int) -> None:
        """/robot_description and /tf_static, once, at the first message's time."""
        from hexpipe.robot.urdf import robot_urdf

        self._robot_model_pending = False
        channel = self._ros_channel(topics.ROBOT_DESCRIPTION, STRING_TYPE, STRING_MSGDEF)
        self._add(channel, stamp_ns, encode_string(robot_urdf()), None)
        channel = self._ros_channel(topics.TF_STATIC, TF_MESSAGE_TYPE, TF_MESSAGE_MSGDEF)
        self._add(channel, stamp_ns, encode_tf_message(stamp_ns + self._time_offset_ns,
                                                       self._tf_model.static_transforms()), None)

    def _add(self, channel: int, stamp_ns: int, data: bytes, log_time_ns: int | None) -> None:
        self._check_open()
        if self._robot_model_pending:
            self._write_robot_model(stamp_ns if log_time_ns is None else log_time_ns)
        log_ns = int(stamp_ns if log_time_ns is None else log_time_ns) + self._time_offset_ns
        stamp_ns = int(stamp_ns) + self._time_offset_ns
        self._writer.add_message(channel_id=channel, log_time=log_ns, data=data,
                                 publish_time=int(stamp_ns), sequence=self._sequence[channel])
        self._sequence[channel] += 1
        self.message_count += 1
        now_s = time.monotonic()
        if self._chunk_started_s is None:
            self._chunk_started_s = now_s
        self._chunk_bytes += len(data) + _MESSAGE_OVERHEAD_BYTES
        if (self._chunk_bytes >= self.chunk_size
                or now_s - self._chunk_started_s >= self.chunk_period_s):
            self.flush()
