"""`hexpipe export-log`: a whole hexpipe MCAP as a ROS 1 bag or a ROS 2 bag (rosbags writers).

Why not `rosbags-convert`: rosbags (0.11) cannot read an MCAP that holds `jsonschema` schema
records (KeyError in its MCAP reader), and hexpipe's JSON channels carry them so Foxglove can
type their fields. Here every topic goes across:
- ROS 2 messages (JointState, Imu, TFMessage, String) as they are (CDR); for ROS 1 the ROS 2
  bag is converted by rosbags' own converter (what `rosbags-convert` runs);
- JSON channels as std_msgs/msg/String holding the JSON text (the schema is lost; the fields are
  all in the text);
- MCAP metadata records (run config, policy, loop timing) as std_msgs/msg/String messages on
  `/hexpipe/metadata`, one per record, `{"name": ..., "metadata": {...}}`, at the first log
  time; in a ROS 2 bag also in metadata.yaml's custom_data.
Needs the `logs` extra (rosbags).
"""

from __future__ import annotations

import shutil
from pathlib import Path

from hexpipe import jsonio
from hexpipe.errors import HexpipeError
from hexpipe.extras import require
from hexpipe.logs.metadata_codec import decode_metadata

STRING = "std_msgs/msg/String"
METADATA_TOPIC = "/hexpipe/metadata"
FORMATS = ("ros1", "ros2")


def _msgtype(name: str) -> str:
    parts = name.split("/")
    return f"{parts[0]}/msg/{parts[1]}" if len(parts) == 2 else name


def default_out(src: Path, to: str) -> Path:
    return src.with_name(src.stem + (".bag" if to == "ros1" else "_ros2"))


def export_log(src: Path, to: str, out: Path | None = None, force: bool = False) -> dict:
    """Write `src` (an MCAP from hexpipe) as a ROS 1 .bag or ROS 2 bag folder; returns counts."""
    require("logs", "rosbags")
    from mcap.reader import make_reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    if to not in FORMATS:
        raise HexpipeError(f"--to {to!r}: use ros1 or ros2")
    src = Path(src)
    if not src.is_file():
        raise HexpipeError(f"{src} does not exist")
    out = Path(out) if out is not None else default_out(src, to)
    if out.exists() and not force:
        raise HexpipeError(f"{out} exists; remove it or pass --force")
    if to == "ros1":
        # ROS 1 messages differ (Header.seq, md5sums): write the ROS 2 bag, then let rosbags'
        # own converter (what `rosbags-convert` runs) make the ROS 1 bag from it.
        import tempfile

        from rosbags.convert.converter import convert

        with tempfile.TemporaryDirectory(dir=out.resolve().parent, prefix=".export-") as tmp:
            result = export_log(src, "ros2", Path(tmp) / "bag")
            part = Path(tmp) / "out.bag"
            convert([Path(tmp) / "bag"], part, "sqlite3", 8, None, "file", None, None,
                    [], [], [], [])
            if out.exists():
                shutil.rmtree(out) if out.is_dir() else out.unlink()
            part.replace(out)
        return {**result, "out": str(out), "format": "ros1"}
    if out.exists():
        shutil.rmtree(out) if out.is_dir() else out.unlink()
    store = get_typestore(Stores.ROS2_HUMBLE)
    String = store.types[STRING]

    with open(src, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        if summary is None:
            raise HexpipeError(f"{src} has no summary or index; run `hexpipe recover {src} "
                               "--out FIXED.mcap` first")
        for schema in summary.schemas.values():
            if schema.encoding == "ros2msg":
                name = _msgtype(schema.name)
                if name not in store.fielddefs:
                    store.register(get_types_from_msg(schema.data.decode(), name))
        records = [{"name": m.name, "metadata": decode_metadata(dict(m.metadata))}
                   for m in reader.iter_metadata()]
        first_ns = summary.statistics.message_start_time if summary.statistics else 0

        from rosbags.rosbag2 import Writer

        writer = Writer(out, version=8)
        counts: dict[str, int] = {}
        with writer:
            conns: dict[int, tuple] = {}

            def connection(topic: str, msgtype: str):
                return writer.add_connection(topic, msgtype, typestore=store)

            def as_string(text: str) -> bytes:
                return bytes(store.serialize_cdr(String(data=text), STRING))

            if records:
                meta_conn = connection(METADATA_TOPIC, STRING)
                for rec in records:
                    writer.write(meta_conn, first_ns, as_string(jsonio.dumps(rec)))
                counts[METADATA_TOPIC] = len(records)
                if hasattr(writer, "set_custom_data"):
                    for rec in records:
                        writer.set_custom_data(rec["name"], jsonio.dumps(rec["metadata"]))
            for schema, channel, message in reader.iter_messages(log_time_order=True):
                entry = conns.get(channel.id)
                if entry is None:
                    if channel.message_encoding == "json":
                        entry = (connection(channel.topic, STRING), "json", STRING)
                    elif channel.message_encoding == "cdr" and schema is not None:
                        name = _msgtype(schema.name)
                        entry = (connection(channel.topic, name), "cdr", name)
                    else:
                        raise HexpipeError(f"{src}: topic {channel.topic} has encoding "
                                           f"{channel.message_encoding!r}, which a ROS bag "
                                           "cannot hold")
                    conns[channel.id] = entry
                conn, kind, name = entry
                if kind == "json":
                    data = as_string(bytes(message.data).decode())
                else:
                    data = bytes(message.data)
                writer.write(conn, message.log_time, data)
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return {"out": str(out), "format": to, "messages": counts}
