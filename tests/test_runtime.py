"""`hexpipe run`: estimator, safety layer, control loop, sim backend, recording, signals."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from hexpipe.control.attitude import AttitudeFilter
from hexpipe.control.estimator import (
    BodyVelocityEstimator,
    foot_positions_body,
    quat_to_matrix,
    tilt_angle_rad,
)
from hexpipe.control.sensor_model import PRESETS
from hexpipe.logs import topics
from hexpipe.robot.names import FOOT_SITES, JOINT_NAMES
from hexpipe.robot.spec import JETHEXA
from hexpipe.runtime.backend import SensorFrame
from hexpipe.runtime.config import RunConfig, SimFaults
from hexpipe.runtime.loop import ControlLoop, LoopTiming, Pacer
from hexpipe.runtime.safety import SafetyConfig, SafetyLayer, SafetyState

REPO = Path(__file__).resolve().parents[1]
PY = sys.executable
G = 9.81


def _quat_about_x(angle_rad: float) -> np.ndarray:
    return np.array([math.cos(angle_rad / 2), math.sin(angle_rad / 2), 0.0, 0.0])


# ---- estimator ---------------------------------------------------------------------------------

def test_forward_kinematics_matches_mujoco_foot_sites():
    import mujoco

    from hexpipe.runtime.sim_backend import SimBackend

    backend = SimBackend(None)
    backend.start()
    m, d = backend.model, backend.data
    rng = np.random.default_rng(3)
    lo, hi = JETHEXA.joint_range_rad[:, 0], JETHEXA.joint_range_rad[:, 1]
    for _ in range(5):
        d.qpos[7:25] = rng.uniform(lo, hi)
        mujoco.mj_kinematics(m, d)
        torso = m.body("torso").id
        rot, pos = d.xmat[torso].reshape(3, 3), d.xpos[torso]
        sites = np.array([rot.T @ (d.site(s).xpos - pos) for s in FOOT_SITES])
        np.testing.assert_allclose(foot_positions_body(d.qpos[7:25]), sites, atol=1e-6)


def test_velocity_estimator_removes_gravity_when_still_and_tilted():
    est = BodyVelocityEstimator(0.02)
    q_tilt = _quat_about_x(math.radians(20))
    accel = quat_to_matrix(q_tilt).T @ np.array([0.0, 0.0, G])  # still: specific force = up
    for _ in range(200):
        v = est.update(np.zeros(3), accel, q_tilt, JETHEXA.home_joint_rad, np.zeros(6, bool))
    np.testing.assert_allclose(v, 0.0, atol=1e-9)


def test_velocity_estimator_integrates_acceleration_and_trusts_static_feet():
    est = BodyVelocityEstimator(0.02)
    level = np.array([1.0, 0, 0, 0])
    # 0.5 s at 1 m/s^2 forward, no stance leg: leaky dead reckoning, tau (1 - exp(-t / tau)).
    for _ in range(25):
        v = est.update(np.zeros(3), [1.0, 0.0, G], level, JETHEXA.home_joint_rad,
                       np.zeros(6, bool))
    assert v[0] == pytest.approx(1.0 * (1 - math.exp(-0.5)), abs=0.01) and abs(v[1]) < 1e-9
    # Then all feet in stance and static joints: leg odometry says the body stands still.
    for _ in range(50):
        v = est.update(np.zeros(3), [0.0, 0.0, G], level, JETHEXA.home_joint_rad,
                       np.ones(6, bool))
    assert np.linalg.norm(v) < 0.01


def test_attitude_filter_converges_to_a_static_tilt():
    filt = AttitudeFilter(tau_s=0.5)
    q_true = _quat_about_x(math.radians(15))
    accel = quat_to_matrix(q_true).T @ np.array([0.0, 0.0, G])
    filt.update(np.zeros(3), [0.0, 0.0, G], 0.02)  # starts level
    for _ in range(300):
        q = filt.update(np.zeros(3), accel, 0.02)
    assert abs(tilt_angle_rad(q) - math.radians(15)) < math.radians(0.5)


def test_estimator_tracks_walking_speed_in_sim():
    """Open-loop tripod in MuJoCo with robot-like sensors: the estimate follows the truth."""
    from hexpipe.stages.run import run

    summary_cfg = RunConfig(open_loop=True, realtime=False, duration_s=6.0)
    from hexpipe.runtime import loop as loop_mod

    seen: list[tuple[float, float]] = []
    original = loop_mod.ControlLoop._record_tick

    def spy(self, frame, quat, joint_vel, obs, *rest):
        seen.append((float(obs[4]), float(frame.extra["ground_truth"]["lin_vel_body_mps"][0])))
        return original(self, frame, quat, joint_vel, obs, *rest)

    loop_mod.ControlLoop._record_tick = spy
    try:
        run(summary_cfg, progress=False)
    finally:
        loop_mod.ControlLoop._record_tick = original
    est, truth = np.array(seen[100:300]).T  # 2..6 s: walking, before the stand-down
    assert truth.mean() > 0.05  # it walks
    assert np.corrcoef(est, truth)[0, 1] > 0.8
    # Leg odometry assumes static stance feet; MuJoCo's feet slip, so it reads ~20 % low.
    assert 0.6 * truth.mean() < est.mean() < 1.1 * truth.mean()


# ---- safety ------------------------------------------------------------------------------------

def _frame(t: float, *, quat=(1.0, 0, 0, 0), joint_stamp=None, imu_stamp=None,
           joints=None) -> SensorFrame:
    return SensorFrame(stamp_s=t, joint_pos_rad=np.array(joints if joints is not None
                                                         else JETHEXA.home_joint_rad),
                       joint_pos_stamp_s=t if joint_stamp is None else joint_stamp,
                       gyro_body_radps=np.zeros(3), accel_body_mps2=np.array([0.0, 0.0, G]),
                       imu_stamp_s=t if imu_stamp is None else imu_stamp,
                       quat_wxyz=np.asarray(quat, dtype=float))


def _layer(**overrides) -> SafetyLayer:
    layer = SafetyLayer(dataclasses.replace(SafetyConfig(), **overrides), JETHEXA.home_joint_rad)
    layer.start(0.0, JETHEXA.home_joint_rad)
    return layer


def test_safety_clamps_rate_and_joint_limits():
    layer = _layer(max_joint_speed_radps=5.0)
    far = JETHEXA.home_joint_rad + 1.0
    out = layer.filter(far, 0.02, 0.02)
    np.testing.assert_allclose(out - JETHEXA.home_joint_rad, 0.1)  # 5 rad/s * 20 ms
    for k in range(200):
        out = layer.filter(np.full(18, 10.0), 0.04 + 0.02 * k, 0.02)
    np.testing.assert_allclose(out, layer.upper)  # ends at the limit (minus margin)
    assert layer.clamp_counts["rate"] > 0 and layer.clamp_counts["limit"] > 0
    assert any(e.kind == "clamp" for e in layer.events)


@pytest.mark.parametrize("frame,reason", [
    (_frame(1.0, quat=_quat_about_x(math.radians(60))), "tilt"),
    (_frame(1.0, imu_stamp=0.8), "stale_sensor"),
    (_frame(1.0, joint_stamp=0.5), "stale_sensor"),
    (_frame(1.0, joints=[np.nan] * 18), "nan_sensor"),
])
def test_safety_trips_latch_and_hold(frame, reason):
    layer = _layer()
    layer.check(_frame(0.5), np.array([1.0, 0, 0, 0]))
    cmd = layer.filter(JETHEXA.home_joint_rad + 0.05, 0.5, 0.02)
    layer.check(frame, frame.quat_wxyz)
    assert layer.state == SafetyState.HOLD
    assert layer.events[-1].kind == "trip" and layer.events[-1].reason == reason
    # Holding: the controller's targets are ignored, the last safe command stays.
    np.testing.assert_array_equal(layer.filter(JETHEXA.home_joint_rad - 0.3, 1.02, 0.02), cmd)
    layer.request_stand_down(1.04, "SIGTERM")  # latched: no way back to run
    assert layer.state == SafetyState.HOLD
    assert not layer.finished(1.5) and layer.finished(2.0)


def test_safety_nan_command_trips():
    layer = _layer()
    out = layer.filter(np.full(18, np.nan), 0.02, 0.02)
    assert layer.state == SafetyState.HOLD and np.all(np.isfinite(out))


def test_stand_down_ramps_to_rest_pose():
    layer = _layer(stand_down_s=1.0, max_joint_speed_radps=100.0)
    start = JETHEXA.home_joint_rad + np.linspace(-0.2, 0.2, 18)
    layer.filter(start, 0.02, 0.02)
    layer.request_stand_down(0.04, "SIGINT")
    mid = layer.filter(start, 0.54, 0.02)
    np.testing.assert_allclose(mid, start + 0.5 * (JETHEXA.home_joint_rad - start))
    end = layer.filter(start, 1.1, 0.02)
    np.testing.assert_allclose(end, JETHEXA.home_joint_rad)
    assert layer.finished(1.1)
    assert [e.kind for e in layer.events][-2:] == ["stand_down", "stand_down_complete"]


# ---- the loop with a fake backend made of real SensorFrames ------------------------------------

class FakeBackend:
    """A robot whose joints follow the commands; tilt and sensor death on request."""

    name = "fake"

    def __init__(self, tilt_at_s: float | None = None, freeze_at_s: float | None = None):
        self.tilt_at_s, self.freeze_at_s = tilt_at_s, freeze_at_s
        self.t = 0.0
        self.pos = JETHEXA.home_joint_rad.copy()
        self.commands: list[tuple[float, np.ndarray]] = []
        self.closed = False

    def start(self) -> SensorFrame:
        return self.read()

    def read(self) -> SensorFrame:
        tilted = self.tilt_at_s is not None and self.t >= self.tilt_at_s
        frozen = self.freeze_at_s is not None and self.t >= self.freeze_at_s
        stamp = self.freeze_at_s if frozen else self.t
        return _frame(self.t, quat=_quat_about_x(math.radians(70 if tilted else 0)),
                      joint_stamp=stamp, imu_stamp=stamp, joints=self.pos)

    def command(self, targets: np.ndarray, move_time_s: float) -> None:
        self.commands.append((self.t, np.asarray(targets).copy()))
        self.pos = np.asarray(targets).copy()

    def advance(self, dt_s: float) -> None:
        self.t += dt_s

    def close(self) -> None:
        self.closed = True


def _loop(backend, duration_s=3.0, **kw) -> ControlLoop:
    from hexpipe.stages.run import _env_defaults

    cpg = _env_defaults().make_cpg()
    return ControlLoop(backend, cpg, SafetyLayer(SafetyConfig(), JETHEXA.home_joint_rad),
                       BodyVelocityEstimator(0.02), rate_hz=50.0,
                       nominal_rate_cpm=cpg.gait.rate_cpm, duration_s=duration_s,
                       realtime=False, **kw)


@pytest.mark.parametrize("fault,reason", [({"tilt_at_s": 1.0}, "tilt"),
                                          ({"freeze_at_s": 1.0}, "stale_sensor")])
def test_loop_stops_and_holds_on_fault(fault, reason):
    backend = FakeBackend(**fault)
    result = _loop(backend).run()
    assert result.end_reason == "safety_stop"
    assert [t["reason"] for t in result.safety["trips"]] == [reason]
    trip_t = result.safety["trips"][0]["stamp_s"]
    assert 1.0 <= trip_t <= 1.2
    after = [c for t, c in backend.commands if t >= trip_t]
    assert len(after) >= 40  # held for hold_s = 1 s at 50 Hz
    for c in after:
        np.testing.assert_array_equal(c, after[0])
    before = np.array([c for t, c in backend.commands if 0.5 < t < trip_t - 0.05])
    assert np.ptp(before, axis=0).max() > 0.1  # it was walking before
    assert backend.closed


def test_loop_runs_duration_then_stands_down():
    backend = FakeBackend()
    result = _loop(backend, duration_s=2.0).run()
    assert result.end_reason == "duration"
    assert result.safety["stand_down_complete"] and not result.safety["trips"]
    np.testing.assert_allclose(backend.commands[-1][1], JETHEXA.home_joint_rad, atol=1e-9)
    assert result.ticks == pytest.approx(50 * (2.0 + SafetyConfig().stand_down_s), abs=2)


@pytest.mark.parametrize("start", ["walking", "standing"])
def test_start_mode_decides_whether_the_gait_grows_from_the_rest_pose(start):
    """`hexpipe run --start standing`: the CPG at rest, so the first commands stay at the home
    pose and the gait grows from there (the env's standing start); walking: on its cycle at
    once (the safety layer's rate limit ramps the servos onto it). Both walk within 1 s."""
    backend = FakeBackend()
    _loop(backend, duration_s=2.0, start=start).run()
    first = np.array([c for t, c in backend.commands if t < 0.1])
    later = np.array([c for t, c in backend.commands if 1.0 < t < 2.0])
    off_home = np.abs(first - JETHEXA.home_joint_rad).max()
    if start == "standing":
        assert off_home < 0.005
    else:
        assert off_home > 0.2
    assert np.ptp(later, axis=0).max() > 0.4  # walking by now, full stride


def test_bad_start_modes_are_refused():
    from hexpipe.errors import HexpipeError
    from hexpipe.stages.run import run

    with pytest.raises(HexpipeError, match="use one of walking, standing"):
        run(RunConfig(open_loop=True, realtime=False, start="sitting"), progress=False)
    with pytest.raises(HexpipeError, match="drop --start"):
        run(RunConfig(excite="chirp", realtime=False, start="standing"), progress=False)
    with pytest.raises(ValueError, match="start must be one of"):
        _loop(FakeBackend(), start="sitting")


def test_pacer_counts_overruns_with_a_fake_clock():
    now = [0.0]
    pacer = Pacer(0.02, clock=lambda: now[0], sleep=lambda s: now.__setitem__(0, now[0] + s),
                  spin_s=0.0)
    timing = LoopTiming(0.02, paced=True)
    for work_s in (0.005, 0.005, 0.065, 0.005, 0.005):
        timing.tick_start_s.append(now[0])
        now[0] += work_s
        pacer.wait(timing)
    # Tick 3 ends at 0.105 s: deadlines 0.06, 0.08, 0.10 have passed; one tick runs at once,
    # two are skipped, and the schedule re-anchors (no burst of catch-up ticks).
    assert timing.overruns == 1 and timing.skipped_deadlines == 2
    periods = np.diff(timing.tick_start_s)
    np.testing.assert_allclose(periods, [0.02, 0.02, 0.065, 0.02], atol=1e-12)


# ---- the sim backend ---------------------------------------------------------------------------

def test_sim_backend_models_robot_sensors():
    from hexpipe.runtime.sim_backend import SimBackend

    backend = SimBackend(None, seed=2)
    frame = backend.start()
    for _ in range(25):
        backend.command(JETHEXA.home_joint_rad, 0.02)
        backend.advance(0.02)
        frame = backend.read()
    step = PRESETS["robot"].joint_resolution_rad
    units = frame.joint_pos_rad / step
    np.testing.assert_allclose(units, np.round(units), atol=1e-9)  # 0.24 deg steps
    assert abs(frame.accel_body_mps2[2] - G) < 0.5  # gravity in the accelerometer
    assert frame.quat_wxyz is None  # raw MPU6050: the pipeline's attitude filter makes it
    stamps = frame.extra["joint_pos_stamps_s"]
    assert stamps.max() <= frame.stamp_s and stamps.min() < stamps.max() - 0.05  # round-robin
    assert frame.stamp_s == pytest.approx(0.5)
    assert "lin_vel_body_mps" in frame.extra["ground_truth"]


@pytest.mark.parametrize("faults,reason", [
    (SimFaults(push_torque_nm=(12.0, 0.0, 0.0), push_at_s=1.0), "tilt"),
    (SimFaults(freeze_imu_at_s=1.0), "stale_sensor"),
])
def test_sim_run_safety_stop(faults, reason, tmp_path):
    from hexpipe.stages.run import run

    rec = tmp_path / "fault.mcap"
    summary = run(RunConfig(open_loop=True, realtime=False, duration_s=4.0, faults=faults,
                            record=str(rec)), progress=False)
    assert summary["end_reason"] == "safety_stop"
    assert summary["safety"]["trips"][0]["reason"] == reason
    events = [e for t, e in _json_messages(rec) if t == topics.SAFETY]
    assert [e["reason"] for e in events if e["kind"] == "trip"] == [reason]


# ---- recordings --------------------------------------------------------------------------------

def _json_messages(path: Path) -> list[tuple[str, dict]]:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return [(ch.topic, json.loads(msg.data)) for _, ch, msg in make_reader(f).iter_messages()
                if ch.message_encoding == "json"]


def _tiny_policy(path: Path) -> Path:
    """A real ONNX actor (46 -> 2, tanh) with the metadata `hexpipe export` writes."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    from hexpipe.stages.run import _env_defaults

    rng = np.random.default_rng(0)
    w = numpy_helper.from_array((0.05 * rng.standard_normal((46, 2))).astype(np.float32), "W")
    b = numpy_helper.from_array(np.array([0.3, -0.2], dtype=np.float32), "B")
    graph = helper.make_graph(
        [helper.make_node("Gemm", ["obs", "W", "B"], ["pre"]),
         helper.make_node("Tanh", ["pre"], ["action"])], "tiny",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, [1, 46])],
        [helper.make_tensor_value_info("action", TensorProto.FLOAT, [1, 2])], [w, b])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    spec = _env_defaults()
    meta = spec.to_metadata()
    for key, value in meta.items():
        entry = model.metadata_props.add()
        entry.key, entry.value = key, json.dumps(value)
    onnx.save(model, str(path))
    return path


def _cli(*args: str) -> list[str]:
    return [PY, "-m", "hexpipe.cli", *args]


def test_run_10s_sim_recording_decodes_with_rosbags_and_mcap(tmp_path):
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader
    from typer.testing import CliRunner

    from hexpipe.cli import app

    policy = _tiny_policy(tmp_path / "policy.onnx")
    rec = tmp_path / "run.mcap"
    res = CliRunner().invoke(app, ["run", "--backend", "sim", "--policy", str(policy),
                                   "--fast", "--duration", "10", "--record", str(rec)])
    assert res.exit_code == 0, res.output
    assert "end: duration" in res.output and "compute p50" in res.output
    # rosbags reads the ROS 2 bag that export-log makes (it cannot open jsonschema records)
    res = CliRunner().invoke(app, ["export-log", str(rec), "--to", "ros2",
                                   "--out", str(tmp_path / "bag")])
    assert res.exit_code == 0, res.output
    with AnyReader([tmp_path / "bag"]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types[topics.JOINT_STATES] == "sensor_msgs/msg/JointState"
        assert types[topics.JOINT_COMMANDS] == "sensor_msgs/msg/JointState"
        assert types[topics.IMU] == "sensor_msgs/msg/Imu"
        conns = [c for c in reader.connections if c.topic == topics.JOINT_STATES]
        msgs = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(conns)]
    assert len(msgs) >= 500 and list(msgs[10].name) == list(JOINT_NAMES)
    with open(rec, "rb") as f:
        reader = make_reader(f)
        counts: dict[str, int] = {}
        for _, ch, _msg in reader.iter_messages():
            counts[ch.topic] = counts.get(ch.topic, 0) + 1
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    for topic in (topics.OBSERVATION, topics.ACTION, topics.CPG_STATE, topics.GROUND_TRUTH):
        assert counts[topic] == counts[topics.JOINT_STATES]
    assert counts[topics.SAFETY] >= 2
    assert {"hexpipe.run", "hexpipe.policy", "hexpipe.loop_timing"} <= set(meta)
    obs = [m for t, m in _json_messages(rec) if t == topics.OBSERVATION][300]["obs"]
    actions = [m for t, m in _json_messages(rec) if t == topics.ACTION]
    assert len(obs) == 46 and actions[300]["policy"]
    # The recorded action is the policy's output on the recorded observation.
    from hexpipe.runtime.policy import OnnxPolicy

    np.testing.assert_allclose(OnnxPolicy(policy)(np.array(obs)), actions[300]["action"],
                               atol=1e-6)
    assert np.ptp([a["action"][0] for a in actions[:400]]) > 1e-3  # it reacts to the state
    summary = json.loads((tmp_path / "run.summary.json").read_text())
    assert summary["end_reason"] == "duration" and summary["ticks"] >= 500


def _wait_for_bytes(path: Path, n_bytes: int, proc: subprocess.Popen, timeout_s=60.0) -> None:
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        if proc.poll() is not None:
            raise AssertionError(f"hexpipe run exited early: {proc.communicate()}")
        if path.exists() and path.stat().st_size >= n_bytes:
            return
        time.sleep(0.1)
    raise AssertionError(f"{path} never reached {n_bytes} bytes")


def test_sigkill_leaves_a_recoverable_file(tmp_path):
    from hexpipe.logs.recover import recover

    rec = tmp_path / "killed.mcap"
    proc = subprocess.Popen(_cli("run", "--open-loop", "--duration", "60", "--record", str(rec)),
                            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        _wait_for_bytes(rec, 60_000, proc)
        time.sleep(1.0)
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.communicate()
    stats = recover(rec, tmp_path / "fixed.mcap")
    assert not stats.was_complete
    assert stats.messages_per_topic.get(topics.JOINT_STATES, 0) >= 25
    assert stats.messages_per_topic.get(topics.SAFETY, 0) >= 1


def test_sigterm_stands_down_and_records_it(tmp_path):
    rec = tmp_path / "term.mcap"
    proc = subprocess.Popen(_cli("run", "--open-loop", "--duration", "60", "--record", str(rec)),
                            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for_bytes(rec, 30_000, proc)
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert "end: stand_down" in out
    events = [e for t, e in _json_messages(rec) if t == topics.SAFETY]
    kinds = [(e["kind"], e["reason"]) for e in events]
    assert ("stand_down", "SIGTERM") in kinds and kinds[-1][0] == "stand_down_complete"
    summary = json.loads((tmp_path / "term.summary.json").read_text())
    assert summary["timing"]["paced"] and summary["timing"]["ticks"] > 50


def test_cli_rejects_policy_with_open_loop(tmp_path):
    res = subprocess.run(_cli("run", "--open-loop", "--policy", "x.onnx"), cwd=REPO, check=False,
                         capture_output=True, text=True)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "--open-loop" in res.stderr


def test_runtime_imports_without_torch_mujoco_sb3():
    code = ("import sys\n"
            "import hexpipe.runtime.loop, hexpipe.runtime.safety, hexpipe.runtime.policy\n"
            "import hexpipe.runtime.hiwonder.backend, hexpipe.runtime.sim_backend\n"
            "import hexpipe.runtime.config, hexpipe.control.estimator\n"
            "bad = [m for m in ('torch', 'mujoco', 'stable_baselines3') if m in sys.modules]\n"
            "assert not bad, bad\n")
    res = subprocess.run([PY, "-c", code], cwd=REPO, capture_output=True, text=True, check=False)
    assert res.returncode == 0, res.stderr


# ---- the hiwonder backend against the servo-bus emulator and the fake IMU ----------------------

class BrokenBackend(FakeBackend):
    def read(self) -> SensorFrame:
        if self.t >= 0.5:
            raise OSError("servo bus timeout")
        return super().read()


def test_loop_turns_a_driver_error_into_a_recorded_safety_stop():
    backend = BrokenBackend()
    result = _loop(backend).run()
    assert result.end_reason == "safety_stop" and backend.closed
    assert result.safety["trips"][0]["reason"] == "sensor_error"
    assert "servo bus timeout" in result.safety["trips"][0]["detail"]["error"]


def test_loop_drives_hiwonder_backend_on_emulated_bus():
    from hexpipe.runtime.emulators.fake_mpu6050 import FakeMPU6050
    from hexpipe.runtime.emulators.servo_bus_emulator import ServoBusEmulator
    from hexpipe.runtime.hiwonder.backend import open_hiwonder

    with ServoBusEmulator(n=18) as emu:
        backend = open_hiwonder(emu.port, FakeMPU6050(accel_noise_g=0.002, gyro_noise_dps=0.05,
                                                     seed=1))
        from hexpipe.stages.run import _env_defaults, readback_aware_safety

        cpg = _env_defaults().make_cpg()
        widened = readback_aware_safety(SafetyConfig(), backend, 0.02)
        assert widened.stale_timeout_s > backend.expected_joint_age_s(0.02)
        # The emulator's worker thread competes for 2 loaded cores here: allow 0.5 s.
        safety = SafetyConfig(stand_down_s=0.5, stale_timeout_s=0.5)
        loop = ControlLoop(backend, cpg, SafetyLayer(safety, JETHEXA.home_joint_rad),
                           BodyVelocityEstimator(0.02), rate_hz=50.0,
                           nominal_rate_cpm=cpg.gait.rate_cpm, duration_s=2.0, realtime=True)
        result = loop.run()
    assert result.end_reason == "duration", result.safety["trips"]
    assert not result.safety["trips"]
    assert result.timing["ticks"] >= 100
    assert result.timing["period_ms_p50"] == pytest.approx(20.0, abs=1.0)


def test_run_with_a_randomized_parameter_set(tmp_path):
    """`--params` takes a `hexpipe randomize` set: physics applied, latency and noise honoured."""
    import yaml

    from hexpipe.runtime.sim_backend import SimBackend, load_params_file
    from hexpipe.stages.run import run

    params = {"friction": 0.6, "torso_mass_scale": 1.2, "obs_latency_steps": 2,
              "action_latency_steps": 1, "sensor_noise_scale": 2.0,
              "push_interval_s": 1.0, "push_force_n": 5.0, "push_duration_s": 0.1}
    path = tmp_path / "set_000.yaml"
    path.write_text(yaml.safe_dump({"name": "t", "seed": 0, "index": 0, "params": params}))
    loaded = load_params_file(path)
    assert {k: loaded.to_dict()[k] for k in params} == params
    backend = SimBackend(None, params=loaded)
    nominal = SimBackend(None)
    torso = backend.model.body("torso").id
    assert backend.model.body_mass[torso] == pytest.approx(1.2 * nominal.model.body_mass[torso])
    frames = [backend.start()]
    for _ in range(5):
        backend.command(JETHEXA.home_joint_rad, 0.02)
        backend.advance(0.02)
        frames.append(backend.read())
    assert frames[-1].stamp_s == pytest.approx(0.1 - 2 * 0.02)  # two reads of latency
    summary = run(RunConfig(open_loop=True, realtime=False, duration_s=2.0, params=str(path)),
                  progress=False)
    assert summary["end_reason"] == "duration"
    assert summary["config"]["backend"]["params"]["friction"] == 0.6


def test_bad_params_file_is_a_one_line_error(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("- just a list\n")
    res = subprocess.run(_cli("run", "--open-loop", "--fast", "--params", str(bad)), cwd=REPO,
                         capture_output=True, text=True, check=False)
    assert res.returncode == 2 and "Traceback" not in res.stderr and "mapping" in res.stderr


def test_rt_priority_is_validated():
    from hexpipe.errors import HexpipeError
    from hexpipe.stages.run import run

    with pytest.raises(HexpipeError, match="rt-priority"):
        run(RunConfig(open_loop=True, realtime=False, rt_priority=0), progress=False)
