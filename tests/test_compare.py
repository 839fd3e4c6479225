"""hexpipe compare: replay of own sim recordings, physics mismatch, messy and JetHexa-shaped
logs (ROS 1 bag, ROS 2 MCAP), log-vs-log, bad inputs; unit tests of cleaning and alignment."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from hexpipe.analysis.alignment import xcorr_lag
from hexpipe.analysis.cleaning import Issue, clean_stream, estimate_orientation
from hexpipe.analysis.comparison import compare_trajectories
from hexpipe.analysis.prepare import CommandSchedule, prepare_log
from hexpipe.analysis.replay import control_schedule, load_replay_model, replay
from hexpipe.analysis.signals import quat_to_rpy
from hexpipe.analysis.sim_recording import record_sim_gait
from hexpipe.logs import McapRecorder, read_log
from hexpipe.robot.names import JETHEXA_ROS_NAMES, JOINT_NAMES

T0_NS = 1_700_000_000 * 10**9  # an epoch-like start: real logs carry wall-clock stamps
HEXPIPE_TO_JETHEXA = {v: k for k, v in JETHEXA_ROS_NAMES.items()}


@pytest.fixture(scope="module")
def recordings(tmp_path_factory) -> dict[str, Path]:
    """Sim recordings of the same gait: nominal, low friction, heavy torso (6 s each)."""
    import mujoco

    from hexpipe.robot.mjcf import load_model

    d = tmp_path_factory.mktemp("recordings")
    out = {"nominal": record_sim_gait(d / "nominal.mcap", 6.0)}
    low_friction = load_model()
    low_friction.geom_friction[:, 0] *= 0.3
    out["friction"] = record_sim_gait(d / "friction.mcap", 6.0, model=low_friction)
    heavy = load_model()
    torso = mujoco.mj_name2id(heavy, mujoco.mjtObj.mjOBJ_BODY, "torso")
    heavy.body_mass[torso] *= 1.6
    heavy.body_inertia[torso] *= 1.6
    out["mass"] = record_sim_gait(d / "mass.mcap", 6.0, model=heavy)
    return out


def _sim_vs_real(path: Path, tmp_path: Path, **prep) -> tuple[dict, object]:
    log = read_log(path)
    model, _ = load_replay_model("flat", 0, tmp_path)
    p = prepare_log(log, model_dt_s=model.opt.timestep, **prep)
    sim = replay(model, p.t_s, p.commands, p.init, move_time_s=0.0)
    return compare_trajectories(p.traj, sim, p.valid), p


def test_replay_of_own_recording_matches_and_physics_mismatch_shows(recordings, tmp_path):
    same, _ = _sim_vs_real(recordings["nominal"], tmp_path)
    assert same["joints"]["mean_rmse_rad"] < 1e-6
    assert abs(same["alignment"]["lag_s"]) < 1e-3
    assert same["diff"]["roll_rms_diff_rad"] < 1e-6 and same["diff"]["xy_final_diff_m"] < 1e-6
    for key in ("friction", "mass"):
        other, _ = _sim_vs_real(recordings[key], tmp_path)
        assert other["joints"]["mean_rmse_rad"] > 1e-3, key  # > 1000x the nominal case
        assert other["diff"]["xy_final_diff_m"] > 5e-3, key
    # Friction makes the feet slip: the sim (nominal friction) walks farther than the log.
    low_mu, _ = _sim_vs_real(recordings["friction"], tmp_path)
    assert low_mu["diff"]["metrics"]["mean_forward_speed"] > 0.0


def test_stage_writes_report_and_documented_metrics(recordings, tmp_path):
    from hexpipe.stages.compare import CompareConfig, run

    out = tmp_path / "report"
    metrics = run(CompareConfig(log=str(recordings["nominal"]), out=str(out)))
    assert set(metrics) == {"input", "alignment", "real", "sim", "diff", "joints"}
    on_disk = json.loads((out / "metrics.json").read_text())
    assert on_disk["joints"]["mean_rmse_rad"] < 1e-6
    assert on_disk["input"]["replay"]["move_time_s"] == 0.0  # from the recording's metadata
    assert on_disk["input"]["config"]["terrain"] == "flat"
    assert set(on_disk["joints"]["per_joint"]) == set(JOINT_NAMES)
    for png in ("joints_left", "joints_right", "stability", "speed", "path"):
        assert (out / f"{png}.png").read_bytes()[:4] == b"\x89PNG"
    html = (out / "report.html").read_text()
    assert len(re.findall(r'<img alt="[^"]*" src="data:image/png;base64,', html)) == 3  # paper figs
    # opens offline: plotly.js is embedded, nothing is fetched (no script src / link href)
    assert not re.search(r"<(script|link|img)[^>]+(src|href)\s*=\s*[\"']?https?:", html)
    assert "Plotly.newPlot" in html and html.count("<script type='text/javascript'>") == 1
    assert "id='headline'" in html
    documented = (Path(__file__).parents[1] / "docs" / "compare.md").read_text()
    for section in ("alignment", "diff", "joints"):
        for field in on_disk[section]:
            assert f"`{field}`" in documented, f"{section}.{field} is not in docs/compare.md"


def _write_messy(path: Path, log, imu_clock_ahead_s: float) -> None:
    """From a clean recording: positions only, duplicated, out-of-order and missing joint
    messages, an IMU whose header clock runs ahead, no command topic."""
    t_j = log.joints.t_ns
    order = list(range(len(t_j)))
    order[40], order[41] = order[41], order[40]  # one pair logged out of order
    gap = set(range(150, 165))  # 0.3 s of joint messages lost
    with McapRecorder(path) as rec:
        for k, i in enumerate(order):
            if i in gap:
                continue
            log_ns = T0_NS + int(t_j[order[min(k, len(order) - 1)]]) + 1_000_000
            for _ in range(2 if i == 80 else 1):  # one message published twice
                rec.write_joint_state("/joint_states", T0_NS + int(t_j[i]), JOINT_NAMES,
                                      log.joints.position[i], log_time_ns=log_ns)
        for i, t in enumerate(log.imu.t_ns):
            rec.write_imu(T0_NS + int(t) + round(imu_clock_ahead_s * 1e9), log.imu.quat_wxyz[i],
                          log.imu.gyro[i], log.imu.accel[i], log_time_ns=T0_NS + int(t) + 2_000_000)


def test_messy_log_is_repaired_and_reported(recordings, tmp_path):
    path = tmp_path / "messy.mcap"
    _write_messy(path, read_log(recordings["nominal"]), imu_clock_ahead_s=0.25)
    cmp, p = _sim_vs_real(path, tmp_path)
    kinds = {i.kind for i in p.issues}
    assert {"out_of_order", "duplicate_stamps", "gap", "clock_offset", "no_velocity",
            "gravity_in_accel", "no_commands"} <= kinds
    assert p.info["clock_offsets_s"]["/imu"] == pytest.approx(0.25, abs=0.002)
    assert p.info["invalid_samples"] > 0  # grid samples inside the gap are left out
    assert p.traj.joint_vel_radps is not None  # derived
    # Gravity removed: the mean vertical acceleration is near 0, not 9.8 (the robot drops onto
    # the floor in the first 0.1 s, so not exactly 0).
    assert abs(np.mean(p.traj.lin_acc_world_mps2[:, 2])) < 1.0
    # The clock correction leaves body rates aligned with the replay (driven by positions).
    assert abs(cmp["alignment"]["imu_lag_s"]) < 0.03
    assert cmp["joints"]["mean_rmse_rad"] < 0.02


def _jethexa_streams(log):
    """JetHexa shape: joint_states 10 Hz (its names, any order, positions only; stamps on
    the epoch), IMU filtered 50 Hz with gravity."""
    names = [HEXPIPE_TO_JETHEXA[n] for n in reversed(JOINT_NAMES)]
    idx = [JOINT_NAMES.index(JETHEXA_ROS_NAMES[n]) for n in names]
    cmd = log.commands
    joints = [(T0_NS + int(cmd.t_ns[i]), cmd.position[i, idx]) for i in range(0, len(cmd.t_ns), 5)]
    imu = [(T0_NS + int(t), log.imu.quat_wxyz[i], log.imu.gyro[i], log.imu.accel[i])
           for i, t in enumerate(log.imu.t_ns)]
    return names, joints, imu


def _ros_messages(typestore, log, ros1: bool):
    from rosbags.typesys.stores.ros2_humble import builtin_interfaces__msg__Time as Time

    mods = typestore.types
    header, js = mods["std_msgs/msg/Header"], mods["sensor_msgs/msg/JointState"]
    imu_t, quat, vec = (mods["sensor_msgs/msg/Imu"], mods["geometry_msgs/msg/Quaternion"],
                        mods["geometry_msgs/msg/Vector3"])

    def hdr(i, t, frame):
        stamp = Time(sec=t // 10**9, nanosec=t % 10**9)
        return header(seq=i, stamp=stamp, frame_id=frame) if ros1 else \
            header(stamp=stamp, frame_id=frame)

    names, joints, imu = _jethexa_streams(log)
    out = [("/jethexa/joint_states", t + 3_000_000, js(header=hdr(i, t, ""), name=names,
            position=q, velocity=np.zeros(0), effort=np.zeros(0)), "sensor_msgs/msg/JointState")
           for i, (t, q) in enumerate(joints)]
    for i, (t, q, w, a) in enumerate(imu):
        out.append(("/jethexa/imu/filtered", t + 1_000_000, imu_t(
            header=hdr(i, t, "imu_link"), orientation=quat(w=q[0], x=q[1], y=q[2], z=q[3]),
            orientation_covariance=np.zeros(9), angular_velocity=vec(x=w[0], y=w[1], z=w[2]),
            angular_velocity_covariance=np.zeros(9),
            linear_acceleration=vec(x=a[0], y=a[1], z=a[2]),
            linear_acceleration_covariance=np.zeros(9)), "sensor_msgs/msg/Imu"))
    return sorted(out, key=lambda m: m[1])


def _check_jethexa_compare(path: Path, tmp_path: Path) -> None:
    cmp, p = _sim_vs_real(path, tmp_path)
    assert p.info["joint_map"] == "jethexa" and p.info["replay_drive"] == "positions"
    assert p.info["rates_hz"]["/jethexa/joint_states"] == pytest.approx(10.0)
    assert p.info["grid_hz"] == pytest.approx(50.0)
    assert {"no_velocity", "gravity_in_accel", "no_commands"} <= {i.kind for i in p.issues}
    # Joint_states are commanded angles: the replayed servos track them within a few degrees.
    assert cmp["joints"]["mean_rmse_rad"] < 0.05
    assert cmp["joints"]["mean_corr"] > 0.9
    assert cmp["ref"]["vertical_accel_std"] is not None


def test_jethexa_ros1_bag_goes_through_compare(recordings, tmp_path):
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    path = tmp_path / "jethexa.bag"
    with Writer(path) as writer:
        conns = {}
        for topic, t, msg, msgtype in _ros_messages(store, read_log(recordings["nominal"]),
                                                    ros1=True):
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=store)
            writer.write(conns[topic], t, store.serialize_ros1(msg, msgtype))
    _check_jethexa_compare(path, tmp_path)


def test_jethexa_ros2_mcap_goes_through_compare(recordings, tmp_path):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    bag = tmp_path / "jethexa_bag"
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {}
        for topic, t, msg, msgtype in _ros_messages(store, read_log(recordings["nominal"]),
                                                    ros1=False):
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=store)
            writer.write(conns[topic], t, store.serialize_cdr(msg, msgtype))
    _check_jethexa_compare(next(bag.glob("*.mcap")), tmp_path)  # a ROS 2 MCAP on its own


def test_log_vs_log(recordings, tmp_path):
    from hexpipe.stages.compare import CompareConfig, run

    out = tmp_path / "ab"
    m = run(CompareConfig(log=str(recordings["nominal"]), log_b=str(recordings["mass"]),
                          out=str(out)))
    assert set(m) == {"input", "alignment", "a", "b", "diff", "joints"}
    assert m["input"]["mode"] == "log-vs-log"
    assert 1e-3 < m["joints"]["mean_rmse_rad"] < 0.05
    assert (out / "report.html").is_file()


def _cli(args: list[str]):
    from typer.testing import CliRunner

    from hexpipe.cli import app

    return CliRunner().invoke(app, args)


def test_bad_inputs_are_one_line_errors(recordings, tmp_path):
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    data = Path(recordings["nominal"]).read_bytes()
    truncated = tmp_path / "truncated.mcap"
    truncated.write_bytes(data[: len(data) // 2])
    no_joints = tmp_path / "imu_only.mcap"
    with McapRecorder(no_joints) as rec:
        for i in range(20):
            rec.write_imu(T0_NS + i * 10**7, [1, 0, 0, 0], [0, 0, 0], [0, 0, 9.81])
    unknown = tmp_path / "unknown_names.mcap"
    with McapRecorder(unknown) as rec:
        for i in range(20):
            rec.write_joint_state("/joint_states", T0_NS + i * 10**7,
                                  [f"servo{k}" for k in range(18)], np.zeros(18))
            rec.write_imu(T0_NS + i * 10**7, [1, 0, 0, 0], [0, 0, 0], [0, 0, 9.81])
    not_a_bag = tmp_path / "folder"
    not_a_bag.mkdir()
    (not_a_bag / "notes.txt").write_text("hi")
    cases = {empty: "empty", truncated: "truncated", no_joints: "JointState",
             unknown: "joint", not_a_bag: "not a ROS 2 bag"}
    for path, words in cases.items():
        out = tmp_path / f"out_{path.name}"
        result = _cli(["compare", str(path), "--out", str(out)])
        assert result.exit_code != 0, path
        lines = result.output.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error:"), result.output
        assert words.lower() in lines[0].lower(), lines[0]
        assert "Traceback" not in result.output
        assert not out.exists()  # no partial output


def test_clean_stream_sorts_merges_and_finds_gaps():
    issues: list[Issue] = []
    t = np.array([0.0, 0.1, 0.3, 0.2, 0.3, 0.4, 1.5, 1.6])
    x = np.arange(len(t), dtype=float)[:, None]
    s = clean_stream("/x", t, {"v": x}, issues)
    np.testing.assert_allclose(s.t_s, [0.0, 0.1, 0.2, 0.3, 0.4, 1.5, 1.6])
    assert s.values["v"][3, 0] == 4.0  # the later of the two 0.3 s samples
    assert s.gaps == [(0.4, 1.5)]
    assert {i.kind for i in issues} == {"out_of_order", "duplicate_stamps", "gap"}


def test_xcorr_lag_finds_a_known_shift():
    dt = 0.01
    t = np.arange(2000) * dt
    rng = np.random.default_rng(3)
    a = np.stack([np.sin(2 * np.pi * 0.7 * t), np.cos(2 * np.pi * 1.3 * t + 0.4)], axis=1)
    a += 0.05 * rng.normal(size=a.shape)
    b = np.roll(a, 7, axis=0)  # b trails a by 70 ms
    lag, peak = xcorr_lag(a, b, dt, 0.3)
    assert lag == pytest.approx(0.07, abs=0.003) and peak > 0.9
    assert xcorr_lag(b, a, dt, 0.3)[0] == pytest.approx(-0.07, abs=0.003)


def test_control_schedule_hold_and_ramp():
    dt = 0.002
    steps = np.arange(50) * dt
    sched = CommandSchedule(np.array([0.0, 0.02, 0.06]), np.array([[1.0], [2.0], [3.0]]) *
                            np.ones((1, 18)), "commands", "/c")
    hold = control_schedule(steps, dt, sched, np.zeros(18))
    assert hold[9, 0] == 1.0 and hold[10, 0] == 2.0 and hold[30, 0] == 3.0
    ramp = control_schedule(steps, dt, sched, np.zeros(18), move_time_s=0.02)
    assert ramp[10, 0] == pytest.approx(1.1) and ramp[19, 0] == pytest.approx(2.0)
    pos = control_schedule(steps, dt, CommandSchedule(sched.t_s, sched.q_rad, "positions", "/j"),
                           np.zeros(18))
    assert pos[4, 0] == pytest.approx(1.0 + (5 * dt) / 0.02)  # linear, target at step end


def test_orientation_estimate_from_a_tilted_still_imu():
    t = np.arange(200) * 0.01
    roll = 0.2
    acc = np.tile([0.0, 9.81 * np.sin(roll), 9.81 * np.cos(roll)], (200, 1))
    q = estimate_orientation(t, np.zeros((200, 3)), acc)
    assert quat_to_rpy(q)[-1, 0] == pytest.approx(roll, abs=1e-3)


def test_closed_loop_runs_the_policy_in_sim_over_the_log_span(tmp_path):
    """--closed-loop: the shipped policy in sim for the log's duration, compared like two logs."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    policy = Path(__file__).resolve().parents[1] / "models" / "rocky" / "policy.onnx"
    log = tmp_path / "run.mcap"

    def cli(*args):
        return subprocess.run([sys.executable, "-m", "hexpipe.cli", *args],
                              capture_output=True, text=True)

    r = cli("run", "--policy", str(policy), "--terrain", "flat", "--duration", "3", "--fast",
            "--record", str(log))
    assert r.returncode == 0, r.stderr
    out = tmp_path / "cl"
    r = cli("compare", str(log), "--terrain", "flat", "--closed-loop", "--policy", str(policy),
            "--out", str(out))
    assert r.returncode == 0, r.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["input"]["mode"] == "closed-loop"
    assert metrics["input"]["closed_loop"]["duration_s"] >= 3.0  # run + its stand-down
    assert (out / "closed_loop_sim.mcap").is_file() and (out / "report.html").is_file()
    # Same policy, physics and seed: the closed loop reproduces the walking part of the run
    # (the log's last 1.5 s are its stand-down, which the closed-loop sim spends walking).
    from hexpipe.logs import read_log

    real, sim = read_log(log).joints, read_log(out / "closed_loop_sim.mcap").joints
    n = int(np.searchsorted(real.t_s - real.t_s[0], 2.5))
    assert np.sqrt(np.mean((real.position[:n] - sim.position[:n]) ** 2)) < 0.02
    assert metrics["joints"]["mean_rmse_rad"] > 0.0
    r = cli("compare", str(log), "--closed-loop", "--out", str(tmp_path / "x"))
    assert r.returncode != 0 and "--policy" in r.stderr and "Traceback" not in r.stderr
