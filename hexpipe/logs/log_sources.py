"""Message sources: one interface over MCAP files (mcap library) and ROS bags (rosbags).

A source lists its topics and yields (topic, log_time_ns, decoded message) for the topics asked
for, in file order. ROS messages (CDR or ROS 1) decode to rosbags message objects (attribute
access: msg.header.stamp.sec, msg.position, ...); JSON messages decode to dicts.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from hexpipe.errors import HexpipeError
from hexpipe.logs.log_files import LogFormat
from hexpipe.logs.metadata_codec import decode_metadata
from hexpipe.logs.robot_log import TopicInfo
from hexpipe.logs.ros2_messages import JOINT_STATE_TYPE, JointStateDecoder

JSON_TYPE = "json"  # TopicInfo.msgtype of a JSON channel without a schema name


def normalize_msgtype(name: str) -> str:
    """'sensor_msgs/JointState' (ROS 1 style) -> 'sensor_msgs/msg/JointState'."""
    parts = name.split("/")
    return f"{parts[0]}/msg/{parts[1]}" if len(parts) == 2 else name


class McapSource:
    """A complete, indexed MCAP file (detect_format has checked the footer)."""

    def __init__(self, path: Path) -> None:
        from mcap.reader import make_reader

        self.path = path
        self._file = open(path, "rb")  # noqa: SIM115 - closed in close()
        self._reader = make_reader(self._file)
        try:
            summary = self._reader.get_summary()
        except Exception as exc:  # noqa: BLE001 - any parse failure means a damaged file
            self.close()
            raise HexpipeError(f"{path} has a damaged summary ({exc}); run `hexpipe recover "
                               f"{path} --out FIXED.mcap` and read that") from None
        if summary is None:
            self.close()
            raise HexpipeError(f"{path} has no summary or index; run `hexpipe recover {path} "
                               "--out FIXED.mcap` to write an indexed copy")
        self._summary = summary
        from hexpipe.logs.integrity import require_intact

        try:
            self.integrity = require_intact(path, summary)  # corrupt chunks: exit 4, one line
        except Exception:
            self.close()
            raise
        counts = summary.statistics.channel_message_counts if summary.statistics else {}
        self.topics: dict[str, TopicInfo] = {}
        for channel in summary.channels.values():
            schema = summary.schemas.get(channel.schema_id)
            if channel.message_encoding == "json":
                msgtype = schema.name if schema else JSON_TYPE
            else:
                msgtype = normalize_msgtype(schema.name) if schema else ""
            info = self.topics.setdefault(channel.topic, TopicInfo(channel.topic, msgtype, 0))
            info.count += counts.get(channel.id, 0)
        self._encodings = {c.topic: c.message_encoding for c in summary.channels.values()}
        self._typestore = None

    def is_json(self, topic: str) -> bool:
        return self._encodings.get(topic) == "json"

    def metadata(self) -> dict[str, dict[str, Any]]:
        out: dict[str, dict[str, Any]] = {}
        try:
            for record in self._reader.iter_metadata():
                out[record.name] = decode_metadata(dict(record.metadata))
        except HexpipeError:
            raise
        except Exception as exc:  # noqa: BLE001 - a damaged metadata record
            from hexpipe.errors import DamagedData

            raise DamagedData(f"{self.path}: a metadata record is damaged "
                              f"({type(exc).__name__}); run `hexpipe recover {self.path} --out "
                              "FIXED.mcap` and use that") from None
        return out

    def _decoder(self, schema, channel):
        if channel.message_encoding == "json":
            return json.loads
        if channel.message_encoding not in ("cdr", "ros1") or schema is None:
            return None
        from rosbags.typesys import get_types_from_msg, get_typestore
        from rosbags.typesys.stores import Stores

        if self._typestore is None:
            self._typestore = get_typestore(Stores.EMPTY)
        name = normalize_msgtype(schema.name)
        if name not in self._typestore.fielddefs:
            self._typestore.register(get_types_from_msg(schema.data.decode(), name))
        if channel.message_encoding == "cdr" and name == JOINT_STATE_TYPE:
            fast = JointStateDecoder()
            return lambda data: fast(data) or self._typestore.deserialize_cdr(data, name)
        if channel.message_encoding == "cdr":
            return lambda data: self._typestore.deserialize_cdr(data, name)
        return lambda data: self._typestore.deserialize_ros1(data, name)

    def messages(self, topics: Iterable[str]) -> Iterator[tuple[str, int, Any]]:
        decoders: dict[int, Any] = {}
        try:
            for schema, channel, message in self._reader.iter_messages(
                    topics=list(topics), log_time_order=False):
                decode = decoders.get(channel.id)
                if decode is None:
                    decode = decoders[channel.id] = self._decoder(schema, channel) or (lambda d: d)
                yield channel.topic, message.log_time, decode(message.data)
        except HexpipeError:
            raise
        except ImportError as exc:  # an optional extra (rosbags) is missing: say which
            from hexpipe.extras import from_import_error

            missing = from_import_error(exc)
            if missing is None:
                raise
            raise missing from None
        except Exception as exc:  # noqa: BLE001 - corrupt chunk, bad CDR, ...
            from hexpipe.errors import DamagedData

            detail = " ".join(str(exc).split())[:200]
            raise DamagedData(f"{self.path} could not be read ({type(exc).__name__}: {detail}); "
                              f"try `hexpipe recover {self.path} --out FIXED.mcap`") from None

    def close(self) -> None:
        self._file.close()


class RosbagsSource:
    """A ROS 1 .bag or a ROS 2 bag directory, through rosbags' AnyReader."""

    def __init__(self, path: Path) -> None:
        from rosbags.highlevel import AnyReader, AnyReaderError

        self.path = path
        self._reader = AnyReader([path])
        try:
            self._reader.open()
        except (AnyReaderError, Exception) as exc:  # noqa: BLE001 - rosbags' errors vary
            raise HexpipeError(f"{path} could not be opened as a ROS bag "
                               f"({type(exc).__name__}: {exc})") from None
        self.topics = {t: TopicInfo(t, normalize_msgtype(i.msgtype or ""), i.msgcount)
                       for t, i in self._reader.topics.items()}

    def is_json(self, topic: str) -> bool:
        return False

    def metadata(self) -> dict[str, dict[str, Any]]:
        return {}

    def messages(self, topics: Iterable[str]) -> Iterator[tuple[str, int, Any]]:
        wanted = set(topics)
        connections = [c for c in self._reader.connections if c.topic in wanted]
        try:
            for connection, log_ns, raw in self._reader.messages(connections=connections):
                yield connection.topic, log_ns, self._reader.deserialize(raw, connection.msgtype)
        except Exception as exc:  # noqa: BLE001
            raise HexpipeError(f"{self.path} could not be read ({type(exc).__name__}: {exc})"
                               ) from None

    def close(self) -> None:
        self._reader.close()


def open_source(path: Path, fmt: LogFormat) -> McapSource | RosbagsSource:
    return McapSource(path) if fmt == "mcap" else RosbagsSource(path)
