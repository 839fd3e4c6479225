"""Recordings that open whole: jsonschema records, /tf + /tf_static + /robot_description,
Unix log times on the robot, strict JSON, and conversion to ROS 1 / ROS 2 bags.

The sim recording is made once per module (2 s, --fast) and read by: jsonschema (every JSON
message against its channel's schema), rosbags (the exported ROS 1 and ROS 2 bags, every topic,
every message, through AnyReader; the ROS 2 bag also through `rosbags-convert`), and Foxglove's
own TypeScript reader @mcap/core under node (installed with npm into a cache folder).
"""

from __future__ import annotations

import ast
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from hexpipe.logs import topics

REPO = Path(__file__).resolve().parents[1]
PY = sys.executable
NPM_PACKAGES = ("@mcap/core@2", "@foxglove/wasm-zstd@1", "@foxglove/wasm-lz4@1")


def _strict_loads(text: str):
    def bad(name):
        raise ValueError(f"non-standard JSON constant {name}")
    return json.loads(text, parse_constant=bad)


@pytest.fixture(scope="module")
def sim_log(tmp_path_factory):
    pytest.importorskip("mujoco")  # the sim backend needs the 'sim' extra
    from hexpipe.runtime.config import RunConfig
    from hexpipe.stages.run import run

    out = tmp_path_factory.mktemp("rec") / "sim.mcap"
    run(RunConfig(open_loop=True, realtime=False, duration_s=2.0, record=str(out)),
        progress=False)
    return out


def _mcap_contents(path: Path):
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        messages = [(ch.topic, schema, ch, msg) for schema, ch, msg in reader.iter_messages()]
    return summary, messages


def test_json_channels_carry_real_jsonschema_records(sim_log):
    import jsonschema

    summary, messages = _mcap_contents(sim_log)
    json_channels = [c for c in summary.channels.values() if c.message_encoding == "json"]
    assert {c.topic for c in json_channels} >= {topics.OBSERVATION, topics.ACTION,
                                                topics.CPG_STATE, topics.SAFETY}
    validators = {}
    for channel in json_channels:
        schema = summary.schemas[channel.schema_id]
        assert schema.encoding == "jsonschema"
        doc = json.loads(schema.data)
        jsonschema.Draft202012Validator.check_schema(doc)
        assert doc["type"] == "object" and doc["properties"], channel.topic
        validators[channel.topic] = jsonschema.Draft202012Validator(doc)
    obs_schema = json.loads(summary.schemas[next(
        c.schema_id for c in json_channels if c.topic == topics.OBSERVATION)].data)
    assert obs_schema["properties"]["obs"]["type"] == "array"
    assert "description" in obs_schema["properties"]["obs"]
    n = 0
    for topic, _, channel, msg in messages:
        if channel.message_encoding == "json":
            validators[topic].validate(_strict_loads(msg.data))
            n += 1
    assert n > 400


def test_robot_description_tf_static_and_tf(sim_log):
    from rosbags.typesys import Stores, get_typestore

    from hexpipe.robot.urdf import TransformModel, robot_urdf

    store = get_typestore(Stores.ROS2_HUMBLE)
    summary, messages = _mcap_contents(sim_log)
    by_topic: dict[str, list] = {}
    for topic, schema, _, msg in messages:
        by_topic.setdefault(topic, []).append((schema, msg))
    (desc_schema, desc), = by_topic[topics.ROBOT_DESCRIPTION]
    assert desc_schema.name == "std_msgs/msg/String"
    assert store.deserialize_cdr(desc.data, "std_msgs/msg/String").data == robot_urdf()
    (static_schema, static), = by_topic[topics.TF_STATIC]
    tf_static = store.deserialize_cdr(static.data, "tf2_msgs/msg/TFMessage")
    assert {t.child_frame_id for t in tf_static.transforms} >= {"LF_foot", "RR_foot", "imu"}
    joint_tf, world_tf = [], []
    for schema, msg in by_topic[topics.TF]:
        tf = store.deserialize_cdr(msg.data, "tf2_msgs/msg/TFMessage")
        (world_tf if tf.transforms[0].header.frame_id == "world" else joint_tf).append(
            (schema, msg))
    assert len(joint_tf) == len(by_topic[topics.JOINT_STATES])
    assert len(world_tf) == len(by_topic[topics.GROUND_TRUTH])  # sim: world -> base_link
    gt = _strict_loads(by_topic[topics.GROUND_TRUTH][-1][1].data)
    last = store.deserialize_cdr(world_tf[-1][1].data, "tf2_msgs/msg/TFMessage").transforms[0]
    t = last.transform.translation
    np.testing.assert_allclose([t.x, t.y, t.z], gt["pos_world_m"], atol=1e-12)
    model = TransformModel()
    for (_, js_msg), (_, tf_msg) in list(zip(by_topic[topics.JOINT_STATES], joint_tf))[::40]:
        js = store.deserialize_cdr(js_msg.data, "sensor_msgs/msg/JointState")
        tf = store.deserialize_cdr(tf_msg.data, "tf2_msgs/msg/TFMessage")
        assert len(tf.transforms) == 18 and tf.transforms[0].header.frame_id == "base_link"
        assert tf.transforms[0].header.stamp.sec == js.header.stamp.sec
        expected = model.transforms(js.position)
        for got, (parent, child, xyz, quat) in zip(tf.transforms, expected):
            assert (got.header.frame_id, got.child_frame_id) == (parent, child)
            r = got.transform.rotation
            np.testing.assert_allclose([r.x, r.y, r.z, r.w], quat, atol=1e-12)
            t = got.transform.translation
            np.testing.assert_allclose([t.x, t.y, t.z], xyz, atol=1e-12)


@pytest.mark.parametrize("fmt", ["ros1", "ros2"])
def test_export_log_converts_whole_and_anyreader_reads_every_topic(sim_log, fmt, tmp_path):
    from rosbags.highlevel import AnyReader

    from hexpipe.logs.export import METADATA_TOPIC

    summary, messages = _mcap_contents(sim_log)
    counts: dict[str, int] = {}
    for topic, *_ in messages:
        counts[topic] = counts.get(topic, 0) + 1
    out = tmp_path / ("run.bag" if fmt == "ros1" else "run_ros2")
    res = subprocess.run([PY, "-m", "hexpipe.cli", "export-log", str(sim_log), "--to", fmt,
                          "--out", str(out)], cwd=REPO, capture_output=True, text=True,
                         check=False, env={**os.environ, "PYTHONPATH": str(REPO)})
    assert res.returncode == 0, res.stderr
    got: dict[str, int] = {}
    with AnyReader([out]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)  # every message decodes
            got[conn.topic] = got.get(conn.topic, 0) + 1
            if conn.topic == topics.OBSERVATION and got[conn.topic] == 1:
                assert len(_strict_loads(msg.data)["obs"]) == 46
            if conn.topic == METADATA_TOPIC:
                assert _strict_loads(msg.data)["name"].startswith("hexpipe.")
    assert got.pop(METADATA_TOPIC) >= 2
    assert got == counts
    assert types[topics.OBSERVATION] == "std_msgs/msg/String"
    assert types[topics.TF] == "tf2_msgs/msg/TFMessage"
    if fmt == "ros2":  # the ROS tools' own converter takes the exported bag on to ROS 1
        exe = Path(PY).with_name("rosbags-convert")
        dst = tmp_path / "converted.bag"
        conv = subprocess.run([str(exe), "--src", str(out), "--dst", str(dst)],
                              capture_output=True, text=True, check=False)
        assert conv.returncode == 0, conv.stderr
        with AnyReader([dst]) as reader:
            assert {c.topic for c in reader.connections} == set(counts) | {METADATA_TOPIC}


def test_export_log_refuses_to_overwrite(sim_log, tmp_path):
    from hexpipe.errors import HexpipeError
    from hexpipe.logs.export import export_log

    out = tmp_path / "x.bag"
    out.write_text("keep")
    with pytest.raises(HexpipeError, match="exists"):
        export_log(sim_log, "ros1", out)
    assert out.read_text() == "keep"
    with pytest.raises(HexpipeError, match="ros1 or ros2"):
        export_log(sim_log, "ros3", tmp_path / "y")


@pytest.fixture(scope="module")
def node_modules():
    node, npm = shutil.which("node"), shutil.which("npm")
    assert node and npm, "node/npm missing: run scripts/system_deps.sh"
    cache = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "hexpipe-tests" / \
        "node"
    cache.mkdir(parents=True, exist_ok=True)
    if not all((cache / "node_modules" / p.rsplit("@", 1)[0]).is_dir() for p in NPM_PACKAGES):
        (cache / "package.json").write_text('{"name": "hexpipe-tests", "private": true}\n')
        res = subprocess.run([npm, "install", "--no-audit", "--no-fund", "--silent",
                              *NPM_PACKAGES], cwd=cache, capture_output=True, text=True,
                             check=False, timeout=300)
        assert res.returncode == 0, res.stderr[-2000:]
    return cache


def test_foxglove_mcap_core_reads_every_channel_with_a_schema(sim_log, node_modules):
    script = node_modules / "read_mcap.mjs"
    shutil.copyfile(REPO / "tests" / "js" / "read_mcap.mjs", script)
    res = subprocess.run(["node", str(script), str(sim_log)], cwd=node_modules,
                         capture_output=True, text=True, check=False, timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
    seen = json.loads(res.stdout)
    summary, messages = _mcap_contents(sim_log)
    counts: dict[str, int] = {}
    for topic, *_ in messages:
        counts[topic] = counts.get(topic, 0) + 1
    channels = {c["topic"]: c for c in seen["channels"]}
    assert set(channels) == set(counts)
    for topic, c in channels.items():
        assert c["count"] == counts[topic], topic
        assert c["schemaEncoding"] in ("ros2msg", "jsonschema"), (topic, c)
        if c["messageEncoding"] == "json":
            assert c["schemaEncoding"] == "jsonschema" and c["properties"], topic
            assert c["badJson"] == 0
    assert {topics.TF, topics.TF_STATIC, topics.ROBOT_DESCRIPTION} <= set(channels)
    assert "hexpipe.run" in seen["metadata"]


def test_run_summary_is_strict_json(sim_log):
    text = sim_log.with_name("sim.summary.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    _strict_loads(text)


def test_robot_recording_uses_unix_time(tmp_path, monkeypatch):
    from hexpipe.logs.reader import read_log
    from hexpipe.runtime.config import HiwonderConfig, RunConfig
    from hexpipe.runtime.emulators.fake_mpu6050 import FakeMPU6050
    from hexpipe.runtime.emulators.servo_bus_emulator import ServoBusEmulator
    from hexpipe.runtime.hiwonder import backend as hiwonder_backend
    from hexpipe.stages.run import run

    real_open = hiwonder_backend.open_hiwonder

    def with_fake_imu(serial_port, i2c_bus=1, calibration_path=None, **kwargs):
        imu = FakeMPU6050(accel_noise_g=0.002, gyro_noise_dps=0.05, seed=1)
        return real_open(serial_port, imu, calibration_path, **kwargs)

    monkeypatch.setattr(hiwonder_backend, "open_hiwonder", with_fake_imu)
    rec = tmp_path / "robot.mcap"
    before = time.time_ns()
    with ServoBusEmulator(n=18) as emu:
        run(RunConfig(backend="hiwonder", open_loop=True, duration_s=1.0, record=str(rec),
                      hiwonder=HiwonderConfig(serial_port=emu.port)), progress=False)
    after = time.time_ns()
    summary, messages = _mcap_contents(rec)
    log_times = [m.log_time for *_, m in messages]
    assert before - 10**9 <= min(log_times) and max(log_times) <= after + 10**9
    log = read_log(rec)
    clock = log.metadata["hexpipe.run"]["clock"]
    assert clock["log_time"] == "unix" and clock["monotonic_to_log_offset_ns"] > 10**18
    assert "hexpipe.loop_timing" in log.metadata  # loop timing stays on the monotonic clock


def test_every_json_write_in_hexpipe_is_strict():
    """No json.dump/json.dumps call in the package can write NaN (hexpipe.jsonio or
    allow_nan=False)."""
    offenders = []
    for path in sorted((REPO / "hexpipe").rglob("*.py")):
        if path.name == "jsonio.py":
            continue
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                    and node.func.attr in ("dump", "dumps")
                    and isinstance(node.func.value, ast.Name) and node.func.value.id == "json"):
                strict = any(k.arg == "allow_nan" and isinstance(k.value, ast.Constant)
                             and k.value.value is False for k in node.keywords)
                if not strict:
                    offenders.append(f"{path.relative_to(REPO)}:{node.lineno}")
    assert not offenders, "use hexpipe.jsonio.dumps/dump: " + ", ".join(offenders)


def test_compare_takes_the_terrain_the_log_records(sim_log, tmp_path):
    from hexpipe.logs.recorder import McapRecorder
    from hexpipe.stages.compare import CompareConfig, resolve_terrain

    said: list[str] = []
    cfg = resolve_terrain(CompareConfig(log=str(sim_log)), said.append)
    assert (cfg.terrain, cfg.seed) == ("flat", 0) and "from the log's metadata" in said[-1]
    rocky = tmp_path / "rocky.mcap"
    with McapRecorder(rocky, {"config": {"backend": "sim", "terrain": "rocky", "seed": 7}}):
        pass
    cfg = resolve_terrain(CompareConfig(log=str(rocky)), said.append)
    assert (cfg.terrain, cfg.seed) == ("rocky", 7)
    robot = tmp_path / "robot.mcap"
    with McapRecorder(robot, {"config": {"backend": "hiwonder", "terrain": "flat"}}):
        pass
    for log in (robot, tmp_path / "other.bag"):
        cfg = resolve_terrain(CompareConfig(log=str(log)), said.append)
        assert cfg.terrain == "flat" and said[-1].startswith("warning:") and \
            "assuming flat ground" in said[-1]
    # an explicit --terrain wins, silently
    n = len(said)
    assert resolve_terrain(CompareConfig(log=str(rocky), terrain="tall-grass"),
                           said.append).terrain == "tall-grass" and len(said) == n


def test_compare_cli_without_terrain_says_where_it_came_from(sim_log, tmp_path):
    from typer.testing import CliRunner

    from hexpipe.cli import app

    res = CliRunner().invoke(app, ["compare", str(sim_log), "--out", str(tmp_path / "cmp")])
    assert res.exit_code == 0, res.output
    assert "terrain: flat (seed 0, from the log's metadata)" in res.output
    metrics = _strict_loads((tmp_path / "cmp" / "metrics.json").read_text())
    assert metrics["input"]["replay"]["terrain"] == "flat"
