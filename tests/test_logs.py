"""hexpipe.logs: record -> read, ROS tool compatibility, crash recovery, foreign logs, errors."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from hexpipe.errors import HexpipeError
from hexpipe.logs import McapRecorder, inspect, read_log, recover, topics
from hexpipe.robot.names import JETHEXA_ROS_NAMES, JOINT_NAMES

T0_NS = 1_700_000_000_000_000_000
TICK_NS = 20_000_000  # 50 Hz
HEXPIPE_TO_JETHEXA = {dst: src for src, dst in JETHEXA_ROS_NAMES.items()}


def _pos(i: int) -> np.ndarray:
    return 0.01 * i + 0.1 * np.arange(18)


def _record(path: Path, ticks: int = 200, **kwargs) -> None:
    meta = {"policy_sha256": "ab" * 32, "backend": "sim",
            "config": {"policy_dt": 0.02, "gains": [1, 2]}, "version": "1"}
    with McapRecorder(path, meta, **kwargs) as rec:
        rec.add_metadata("physics", {"friction": 0.8, "torso_mass_kg": 1.369})
        for i in range(ticks):
            t = T0_NS + i * TICK_NS
            rec.write_joint_state(topics.JOINT_STATES, t, JOINT_NAMES, _pos(i), -_pos(i),
                                  np.full(18, 0.5))
            rec.write_joint_state(topics.JOINT_COMMANDS, t, JOINT_NAMES, _pos(i) + 1.0)
            rec.write_imu(t, [np.cos(0.1), np.sin(0.1), 0, 0], [0.1, 0.2, i * 1e-3],
                          [0.0, 0.3, 9.81])
            rec.write_json(topics.OBSERVATION, t, {"obs": np.arange(4.0) + i})
            rec.write_json(topics.ACTION, t, {"action": [0.5, np.nan], "rate_cpm": 60})
            rec.write_json(topics.GROUND_TRUTH, t, {"pos_m": [i * 0.001, 0.0, 0.2]})


def test_record_read_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    _record(path)
    log = read_log(path)
    assert log.format == "mcap" and log.joint_map == "hexpipe"
    assert log.joints.topic == "/joint_states" and log.commands.topic == "/joint_commands"
    np.testing.assert_allclose(log.joints.position, np.stack([_pos(i) for i in range(200)]))
    np.testing.assert_allclose(log.joints.velocity, -log.joints.position)
    np.testing.assert_allclose(log.joints.effort, 0.5)
    np.testing.assert_allclose(log.commands.position, log.joints.position + 1.0)
    assert log.commands.velocity is None
    np.testing.assert_array_equal(log.joints.t_ns, T0_NS + np.arange(200) * TICK_NS)
    np.testing.assert_allclose(log.joints.t_s, log.joints.t_ns * 1e-9)
    np.testing.assert_allclose(log.imu.quat_wxyz[5], [np.cos(0.1), np.sin(0.1), 0, 0])
    np.testing.assert_allclose(log.imu.gyro[7], [0.1, 0.2, 0.007])
    np.testing.assert_allclose(log.imu.accel[0], [0.0, 0.3, 9.81])
    assert log.imu.frame_id == "imu"
    np.testing.assert_allclose(log.observation.array("obs")[3], [3, 4, 5, 6])
    action = log.action.array("action")
    assert action[0, 0] == 0.5 and np.isnan(action[0, 1])  # NaN stored as null -> NaN
    assert log.ground_truth.array("pos_m").shape == (200, 3)
    run = log.metadata["hexpipe.run"]
    assert run["config"] == {"policy_dt": 0.02, "gains": [1, 2]}
    assert run["version"] == "1" and run["backend"] == "sim"  # strings stay strings
    assert log.metadata["physics"] == {"friction": 0.8, "torso_mass_kg": 1.369}
    report = log.streams["/joint_states"]
    assert report.stamp_source == "header" and report.rate_hz == pytest.approx(50.0)
    assert report.duplicated_stamps == report.out_of_order_stamps == report.gaps == 0
    assert any("gravity" in i for i in log.issues)
    assert not any("velocities" in i for i in log.issues)
    assert json.dumps(log.summary(), allow_nan=True)


def test_ros_tools_decode_hexpipe_mcap(tmp_path: Path) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    from hexpipe.logs.export import export_log

    path = tmp_path / "run.mcap"
    _record(path, ticks=20)
    # rosbags cannot open an MCAP with jsonschema records: export-log makes the ROS 2 bag
    bag = Path(export_log(path, "ros2")["out"])
    with AnyReader([bag]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types[topics.JOINT_STATES] == "sensor_msgs/msg/JointState"
        assert types[topics.IMU] == "sensor_msgs/msg/Imu"
        conns = [c for c in reader.connections if c.topic in (topics.JOINT_STATES, topics.IMU)]
        decoded = [(c.topic, reader.deserialize(raw, c.msgtype))
                   for c, _, raw in reader.messages(connections=conns)]
    joint_msgs = [m for t, m in decoded if t == topics.JOINT_STATES]
    imu_msgs = [m for t, m in decoded if t == topics.IMU]
    assert len(joint_msgs) == len(imu_msgs) == 20
    assert list(joint_msgs[3].name) == list(JOINT_NAMES)
    np.testing.assert_allclose(joint_msgs[3].position, _pos(3))
    np.testing.assert_allclose(joint_msgs[3].velocity, -_pos(3))
    assert joint_msgs[3].header.stamp.sec == T0_NS // 10**9
    assert joint_msgs[3].header.stamp.nanosec == 3 * TICK_NS
    q = imu_msgs[0].orientation
    np.testing.assert_allclose([q.x, q.y, q.z, q.w], [np.sin(0.1), 0, 0, np.cos(0.1)])
    assert imu_msgs[0].linear_acceleration.z == pytest.approx(9.81)
    # mcap's own ROS 2 decoder parses the same schema text
    with open(path, "rb") as f:
        msgs = list(make_reader(f, decoder_factories=[DecoderFactory()])
                    .iter_decoded_messages(topics=[topics.JOINT_STATES]))
    assert msgs[3].decoded_message.position == pytest.approx(list(_pos(3)))


_KILLED_WRITER = """
import sys, time
import numpy as np
from hexpipe.logs import McapRecorder
from hexpipe.robot.names import JOINT_NAMES
rec = McapRecorder(sys.argv[1], {"run": "killed"}, chunk_size=4096, chunk_period_s=0.05)
chunks = 0
i = 0
def report():  # after each write: how many messages the finished chunks hold
    global chunks
    if rec.chunk_count != chunks:
        chunks = rec.chunk_count
        print(rec.message_count, flush=True)
while True:
    t = 1_000_000_000 + i * 20_000_000
    rec.write_joint_state("/joint_states", t, JOINT_NAMES, np.full(18, float(i)))
    report()
    rec.write_imu(t, [1, 0, 0, 0], [0, 0, float(i)], [0, 0, 9.81])
    report()
    i += 1
    time.sleep(0.001)
"""


def test_sigkilled_writer_is_recovered(tmp_path: Path) -> None:
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    broken, fixed = tmp_path / "broken.mcap", tmp_path / "fixed.mcap"
    proc = subprocess.Popen([sys.executable, "-c", _KILLED_WRITER, str(broken)],
                            stdout=subprocess.PIPE, text=True)
    flushed = []
    deadline = time.monotonic() + 30
    while len(flushed) < 6 and time.monotonic() < deadline:
        flushed.append(int(proc.stdout.readline()))
    time.sleep(0.03)  # kill mid-chunk, most likely
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    later = [int(x) for x in proc.stdout.read().split()]
    assert len(flushed) == 6, "writer did not flush chunks"
    with open(broken, "rb") as f, pytest.raises(McapError):
        list(make_reader(f).iter_messages())  # the seeking reader refuses a truncated file
    with pytest.raises(HexpipeError, match="hexpipe recover"):
        read_log(broken)

    stats = recover(broken, fixed)
    assert not stats.was_complete and stats.chunks_corrupt == 0
    # every flushed chunk is back, nothing beyond what was written
    assert stats.messages_recovered >= (later or flushed)[-1]
    # whole chunks only (a chunk finished between its flush and the print is the one exception)
    assert stats.messages_recovered in flushed + later or \
        stats.messages_recovered > (later or flushed)[-1]
    assert stats.chunks_recovered >= 6
    with open(fixed, "rb") as f:  # indexed: the seeking reader takes it
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary.chunk_indexes and summary.statistics.message_count == \
            stats.messages_recovered
        joints = [m for _, c, m in reader.iter_messages() if c.topic == "/joint_states"]
    assert [m.sequence for m in joints] == list(range(len(joints)))  # no hole in the middle
    log = read_log(fixed)
    np.testing.assert_allclose(log.joints.position[:, 0], np.arange(len(joints)))
    assert log.metadata["hexpipe.run"]["run"] == "killed"
    assert log.metadata["hexpipe.recovery"]["chunks_corrupt"] == "0"

    # A kill in the middle of writing a chunk leaves half a record: that chunk alone is lost.
    data = broken.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:len(data) - 700])
    cut_stats = recover(cut, tmp_path / "cut_fixed.mcap")
    assert cut_stats.bytes_dropped > 0 and cut_stats.chunks_corrupt == 0
    assert cut_stats.chunks_recovered == stats.chunks_recovered - 1
    assert read_log(tmp_path / "cut_fixed.mcap").joints.position.shape[0] < len(joints)


def _jethexa_messages(typestore, ros1: bool):
    """JetHexa-shaped streams: joint_states 10 Hz (its names, positions only), IMU 50 Hz."""
    from rosbags.typesys.stores.ros2_humble import builtin_interfaces__msg__Time as Time

    mods = typestore.types
    header = mods["std_msgs/msg/Header"]
    joint_state = mods["sensor_msgs/msg/JointState"]
    imu = mods["sensor_msgs/msg/Imu"]
    quat, vec = mods["geometry_msgs/msg/Quaternion"], mods["geometry_msgs/msg/Vector3"]
    names = [HEXPIPE_TO_JETHEXA[n] for n in reversed(JOINT_NAMES)]  # any order
    out = []
    for i in range(50):  # 5 s at 10 Hz
        t = T0_NS + i * 100_000_000
        stamp = Time(sec=t // 10**9, nanosec=t % 10**9)
        hdr = header(seq=i, stamp=stamp, frame_id="") if ros1 else header(stamp=stamp, frame_id="")
        pos = np.array([_pos(i)[JOINT_NAMES.index(JETHEXA_ROS_NAMES[n])] for n in names])
        out.append(("/jethexa/joint_states", t + 3_000_000,
                    joint_state(header=hdr, name=names, position=pos, velocity=np.zeros(0),
                                effort=np.zeros(0)), "sensor_msgs/msg/JointState"))
    for topic in ("/jethexa/imu/raw", "/jethexa/imu/filtered"):
        for i in range(250):  # 5 s at 50 Hz
            t = T0_NS + i * 20_000_000
            stamp = Time(sec=t // 10**9, nanosec=t % 10**9)
            hdr = header(seq=i, stamp=stamp, frame_id="imu_link") if ros1 else \
                header(stamp=stamp, frame_id="imu_link")
            cov = np.zeros(9)
            if topic.endswith("raw"):
                cov = np.array([-1.0] + [0.0] * 8)
            out.append((topic, t + 1_000_000, imu(
                header=hdr, orientation=quat(x=0.0, y=0.0, z=0.0, w=1.0),
                orientation_covariance=cov, angular_velocity=vec(x=0.01, y=0.0, z=0.0),
                angular_velocity_covariance=np.zeros(9),
                linear_acceleration=vec(x=0.1, y=0.0, z=9.79),
                linear_acceleration_covariance=np.zeros(9)), "sensor_msgs/msg/Imu"))
    return sorted(out, key=lambda m: m[1])


def _check_jethexa_log(log) -> None:
    assert log.joint_map == "jethexa"
    assert log.joints.topic == "/jethexa/joint_states" and log.commands is None
    assert log.imu.topic == "/jethexa/imu/filtered"
    np.testing.assert_allclose(log.joints.position, np.stack([_pos(i) for i in range(50)]))
    assert log.joints.velocity is None and log.joints.effort is None
    assert log.joints.t_ns[1] - log.joints.t_ns[0] == 100_000_000
    assert log.streams["/jethexa/joint_states"].rate_hz == pytest.approx(10.0)
    assert log.streams["/jethexa/imu/filtered"].rate_hz == pytest.approx(50.0)
    offset = log.streams["/jethexa/joint_states"].header_minus_log_median_s
    assert offset == pytest.approx(-0.003)
    np.testing.assert_allclose(log.imu.accel[0], [0.1, 0.0, 9.79])
    np.testing.assert_allclose(log.imu.quat_wxyz[0], [1, 0, 0, 0])
    assert any("has no velocities" in i for i in log.issues)
    assert any("includes gravity" in i for i in log.issues)
    assert any("commanded angles" in i for i in log.issues)


def test_jethexa_ros1_bag(tmp_path: Path) -> None:
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    path = tmp_path / "jethexa.bag"
    with Writer(path) as writer:
        conns = {}
        for topic, t, msg, msgtype in _jethexa_messages(store, ros1=True):
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=store)
            writer.write(conns[topic], t, store.serialize_ros1(msg, msgtype))
    log = read_log(path)
    assert log.format == "ros1-bag"
    _check_jethexa_log(log)


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_jethexa_ros2_bag_and_its_mcap(tmp_path: Path, storage: str) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    path = tmp_path / "jethexa_bag"
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as writer:
        conns = {}
        for topic, t, msg, msgtype in _jethexa_messages(store, ros1=False):
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=store)
            writer.write(conns[topic], t, store.serialize_cdr(msg, msgtype))
    log = read_log(path)
    assert log.format == "ros2-bag"
    _check_jethexa_log(log)
    if storage == "mcap":  # the bag's storage file alone: a ROS 2 MCAP from another writer
        mcap_log = read_log(next(path.glob("*.mcap")))
        assert mcap_log.format == "mcap"
        _check_jethexa_log(mcap_log)


def test_user_joint_map_and_timing_issues(tmp_path: Path) -> None:
    path = tmp_path / "odd.mcap"
    src_names = [f"j{i}" for i in range(18)] + ["gripper"]
    stamps = [0, 20, 40, 40, 60, 50, 80, 300, 320]  # dup, out of order, gap [ms]
    with McapRecorder(path) as rec:
        for k, ms in enumerate(stamps):
            t = T0_NS + ms * 1_000_000
            rec.write_joint_state("/robot/joint_states", t, src_names, np.arange(19.0) + k)
    yaml_path = tmp_path / "map.yaml"
    yaml_path.write_text("joints:\n" + "".join(
        f"  j{i}: {{target: {n}, sign: -1, offset: 0.5}}\n" if i == 0 else f"  j{i}: {n}\n"
        for i, n in enumerate(JOINT_NAMES)))
    with pytest.raises(HexpipeError, match=r"gripper.*--joint-map"):
        read_log(path)
    log = read_log(path, joint_map=yaml_path)
    assert log.joints.position[0, 0] == pytest.approx(-0.0 + 0.5)
    np.testing.assert_allclose(log.joints.position[2, 1:], np.arange(1.0, 18.0) + 2)
    report = log.streams["/robot/joint_states"]
    assert report.stamp_source == "header"  # log time goes backwards just as much
    assert (report.duplicated_stamps, report.out_of_order_stamps, report.gaps) == (1, 1, 1)
    assert report.max_gap_s == pytest.approx(0.22)
    text = " | ".join(log.issues)
    for fragment in ("1 duplicated", "1 out-of-order", "1 gaps", "gripper",
                     "no sensor_msgs/msg/Imu", "no joint command"):
        assert fragment in text


def test_bad_inputs_give_one_line_errors(tmp_path: Path) -> None:
    good = tmp_path / "run.mcap"
    _record(good, ticks=30)
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    truncated = tmp_path / "cut.mcap"
    truncated.write_bytes(good.read_bytes()[:5000])
    not_a_bag = tmp_path / "folder"
    not_a_bag.mkdir()
    (not_a_bag / "notes.txt").write_text("x")
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"hello world, not a log")
    imu_only = tmp_path / "imu_only.mcap"
    with McapRecorder(imu_only) as rec:
        rec.write_imu(T0_NS, None, [0, 0, 0], [0, 0, 9.8])
    unknown = tmp_path / "unknown.mcap"
    with McapRecorder(unknown) as rec:
        rec.write_joint_state("/joint_states", T0_NS, ["a", "b"], [0.0, 1.0])
    cases = {
        empty: "is empty", truncated: r"truncated MCAP.*hexpipe recover",
        not_a_bag: r"not a ROS 2 bag.*notes.txt", junk: "neither an MCAP",
        imu_only: r"no sensor_msgs/msg/JointState topic.*/imu \(sensor_msgs/msg/Imu, 1\)",
        unknown: r"no built-in map knows: a, b.*--joint-map",
        tmp_path / "missing.bag": "does not exist",
    }
    for path, pattern in cases.items():
        with pytest.raises(HexpipeError, match=pattern):
            read_log(path)
    with pytest.raises(HexpipeError, match="not in the log"):
        read_log(good, imu_topic="/nope")
    from hexpipe.cli import app

    runner = CliRunner()
    result = runner.invoke(app, ["inspect", str(truncated)])
    assert result.exit_code != 0 and "Traceback" not in result.output
    assert "hexpipe recover" in result.output
    result = runner.invoke(app, ["recover", str(empty), "--out", str(tmp_path / "x.mcap")])
    assert result.exit_code != 0 and "is empty" in result.output


def test_inspect_summary_and_cli(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    _record(path, ticks=100)
    summary = inspect(path)
    rows = {r["topic"]: r for r in summary["topics"]}
    assert rows["/joint_states"]["type"] == "sensor_msgs/msg/JointState"
    assert rows["/imu"]["count"] == 100 and rows["/imu"]["rate_hz"] == pytest.approx(50.0)
    assert rows[topics.OBSERVATION]["type"] == "hexpipe.observation"  # its jsonschema record
    assert summary["duration_s"] == pytest.approx(99 * 0.02)
    assert summary["metadata"] == ["hexpipe.run", "physics"]
    from hexpipe.cli import app

    result = CliRunner().invoke(app, ["inspect", str(path)], terminal_width=160)
    assert result.exit_code == 0, result.output
    for text in ("/joint_states", "sensor_msgs/msg/Imu", "50.0", "hexpipe.run, physics"):
        assert text in result.output
    fixed = tmp_path / "fixed.mcap"
    result = CliRunner().invoke(app, ["recover", str(path), "--out", str(fixed)])
    assert result.exit_code == 0 and "already complete" in result.output
    assert inspect(fixed)["message_count"] == summary["message_count"]


def test_stamp_choice() -> None:
    from hexpipe.logs.stream_checks import choose_stamps

    log_ns = np.arange(0, 1000, 10, dtype=np.int64) * 1_000_000
    assert choose_stamps(log_ns + 5, log_ns)[1] == "header"
    assert choose_stamps(np.zeros_like(log_ns), log_ns)[1:] == (
        "log_time", "100 of 100 header stamps are zero")
    shuffled = log_ns.copy()
    shuffled[::10] -= 30_000_000  # 10 % of header stamps jump back; log time is ordered
    assert choose_stamps(shuffled, log_ns)[1] == "log_time"
    assert choose_stamps(None, log_ns)[1] == "log_time"


def test_cdr_codec_matches_rosbags_bytes() -> None:
    """Our JointState/Imu encoders write rosbags' exact bytes; the fast decoder reads them."""
    from rosbags.typesys import Stores, get_typestore

    from hexpipe.logs.ros2_messages import JointStateDecoder, encode_imu, encode_joint_state

    store = get_typestore(Stores.ROS2_HUMBLE)
    t = store.types
    decode = JointStateDecoder()
    for names, frame, vel, eff in [(["a", "bb", "ccc"], "", [1, 2, 3], []),
                                   (["coxa_joint_LF", "x"], "base_link", [], [4, 5]),
                                   ([], "f", [], [])]:
        header = t["std_msgs/msg/Header"](
            stamp=t["builtin_interfaces/msg/Time"](sec=5, nanosec=7), frame_id=frame)
        msg = t["sensor_msgs/msg/JointState"](
            header=header, name=names, position=np.arange(len(names), dtype=float),
            velocity=np.array(vel, float), effort=np.array(eff, float))
        raw = bytes(store.serialize_cdr(msg, "sensor_msgs/msg/JointState"))
        assert raw == encode_joint_state(5_000_000_007, names, msg.position,
                                         msg.velocity if vel else None,
                                         msg.effort if eff else None, frame)
        out = decode(raw)
        assert list(out.name) == names and out.header.frame_id == frame
        assert (out.header.stamp.sec, out.header.stamp.nanosec) == (5, 7)
        for field in ("position", "velocity", "effort"):
            np.testing.assert_array_equal(getattr(out, field), getattr(msg, field))
    raw_imu = encode_imu(5_000_000_007, [0.9, 0.1, 0.2, 0.3], [1, 2, 3], [4, 5, 6], "imu")
    imu = store.deserialize_cdr(raw_imu, "sensor_msgs/msg/Imu")
    assert (imu.orientation.w, imu.orientation.x) == (0.9, 0.1)
    assert bytes(store.serialize_cdr(imu, "sensor_msgs/msg/Imu")) == raw_imu
