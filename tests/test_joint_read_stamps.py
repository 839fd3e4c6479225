"""Per-joint read stamps (issue 12 leftover): recordings on the robot's round-robin bus carry
each joint reading's read time (`/hexpipe/joint_read_stamps`), they follow the bus model's
schedule, old logs without them still load, and calibrate samples the sim at them."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hexpipe.control.bus_model import HOUSEKEEPING, BusModel
from hexpipe.logs import read_log, topics
from hexpipe.sim.params import PhysicalParams

PERIOD = 0.02
TRUE = PhysicalParams(friction=0.45, torso_mass_scale=1.2, kp_scale=(0.72,) * 18,
                      action_latency_steps=1)


def _run_sim(path: Path, seconds: float, bus: str = "lx115200", seed: int = 0,
             params: Path | None = None) -> Path:
    args = [sys.executable, "-m", "hexpipe.cli", "run", "--backend", "sim", "--open-loop",
            "--duration", str(seconds), "--fast", "--bus", bus, "--seed", str(seed),
            "--record", str(path)]
    if params is not None:
        args += ["--params", str(params)]
    r = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return path


def _true_params_file(tmp_path: Path) -> Path:
    import yaml

    p = tmp_path / "true.yaml"
    p.write_text(yaml.safe_dump({"params": {"friction": 0.45, "torso_mass_scale": 1.2,
                                            "kp_scale": [0.72] * 18,
                                            "action_latency_steps": 1}}))
    return p


@pytest.fixture(scope="module")
def rr_log(tmp_path_factory) -> Path:
    return _run_sim(tmp_path_factory.mktemp("rr") / "rr.mcap", 3.0)


def test_recorded_read_stamps_follow_the_bus_model(rr_log):
    log = read_log(str(rr_log))
    assert topics.JOINT_READ_STAMPS in log.json
    offsets = log.joint_read_offsets_s()
    assert offsets is not None and offsets.shape == (len(log.joints.t_ns), 18)
    assert np.isfinite(offsets).all() and offsets.min() >= -1e-9  # header stamp = oldest
    read_s = log.joints.t_ns[:, None] * 1e-9 + offsets
    # The schedule the bus model predicts: frame 0 is the start-up read of every servo at
    # t = 0; frame i holds the latest reply of each joint up to the end of tick i - 1.
    bus = BusModel("lx115200", PERIOD)
    expected = np.zeros(18)
    rows = [expected.copy()]
    for k in range(len(read_s) - 1):
        for joint, offset in bus.tick():
            if joint != HOUSEKEEPING:
                expected[joint] = k * PERIOD + offset
        rows.append(expected.copy())
    np.testing.assert_allclose(read_s, np.array(rows), atol=2e-9)
    ages = np.ptp(read_s[10:], axis=1)  # newest - oldest reading in one message
    assert 0.08 < ages.max() <= bus.expected_joint_age_s()


def test_read_stamps_channel_has_a_described_schema(rr_log):
    from mcap.reader import make_reader

    with open(rr_log, "rb") as f:
        summary = make_reader(f).get_summary()
    channel = next(c for c in summary.channels.values()
                   if c.topic == topics.JOINT_READ_STAMPS)
    schema = json.loads(summary.schemas[channel.schema_id].data)
    assert summary.schemas[channel.schema_id].encoding == "jsonschema"
    assert "read_offset_s" in schema["properties"]
    assert "read time" in schema["properties"]["read_offset_s"]["description"]


def test_ideal_bus_and_old_logs_mean_every_joint_at_its_stamp(tmp_path):
    from hexpipe.analysis.prepare import joint_readings, prepare_log
    from hexpipe.analysis.sim_recording import record_sim_gait

    ideal = read_log(str(_run_sim(tmp_path / "ideal.mcap", 1.0, bus="ideal")))
    np.testing.assert_allclose(ideal.joint_read_offsets_s(), 0.0, atol=1e-9)
    # a log written without the channel (older hexpipe, foreign logs) loads as before
    old = read_log(str(record_sim_gait(tmp_path / "old.mcap", duration_s=2.0)))
    assert old.joint_read_offsets_s() is None
    assert joint_readings(old, 0) is None
    pl = prepare_log(old)
    assert pl.joint_readings is None and pl.info["joint_read_stamps"] is False


def test_prepared_joints_sit_at_their_read_times(rr_log):
    """compare / calibrate place each joint at its own read time: on the round-robin bus the
    prepared joint angles track the simulator's truth far better than the header stamps do."""
    from hexpipe.analysis.prepare import prepare_log
    from hexpipe.logs.robot_log import RobotLog

    log = read_log(str(rr_log))
    pl = prepare_log(log)
    assert pl.joint_readings is not None and pl.info["joint_read_stamps"]
    assert all(np.all(np.diff(t) > 0) for t, _ in pl.joint_readings)
    # each reading counted once: about 3.6 reads per tick over 18 joints
    n_reads = sum(len(t) for t, _ in pl.joint_readings)
    assert n_reads == pytest.approx(3.6 * len(pl.t_s), rel=0.1)
    no_stamps = RobotLog(**{**log.__dict__, "json": {k: v for k, v in log.json.items()
                                                      if k != topics.JOINT_READ_STAMPS}})
    stale = prepare_log(no_stamps).traj.joint_pos_rad
    # the reading of each joint at its read time is the truth to sensor noise; the spline
    # through them vs the stale header-stamp resampling, against the readings themselves
    err_new, err_old = [], []
    for j, (t, q) in enumerate(pl.joint_readings):
        sel = (t > 0.5) & (t < pl.t_s[-1] - 0.1)
        err_new.append(q[sel] - np.interp(t[sel], pl.t_s, pl.traj.joint_pos_rad[:, j]))
        err_old.append(q[sel] - np.interp(t[sel], pl.t_s, stale[:, j]))
    rms_new = float(np.sqrt(np.mean(np.concatenate(err_new) ** 2)))
    rms_old = float(np.sqrt(np.mean(np.concatenate(err_old) ** 2)))
    assert rms_new < 0.004 < 0.02 < rms_old


def _calibration_data(path: Path, model):
    from hexpipe.stages.calibrate import CalibrateConfig, _load

    return _load(str(path), CalibrateConfig((str(path),), "unused"), float(model.opt.timestep))


def test_calibrate_residuals_at_read_stamps_vanish_with_the_true_parameters(tmp_path,
                                                                             monkeypatch):
    """With the parameters that made the log, the simulator sampled at each reading's stamp
    reproduces the round-robin log to its quantization; ignoring the stamps it cannot."""
    from hexpipe.analysis import calibrate as C
    from hexpipe.analysis.replay import load_replay_model

    log = _run_sim(tmp_path / "t.mcap", 3.0, params=_true_params_file(tmp_path))
    model, _ = load_replay_model("flat", 0, tmp_path, None)
    rmse = {}
    for stamps in (True, False):
        if not stamps:  # the same log read as a recording without the stamps channel
            from hexpipe.logs.robot_log import RobotLog

            monkeypatch.setattr(RobotLog, "joint_read_offsets_s", lambda self: None)
        lg = _calibration_data(log, model)
        assert (lg.readings is not None) == stamps
        ws = C.WindowSim(model, [lg], C.choose_windows([lg], 1.0, 2))
        sim = ws.simulate([TRUE], [ws.controls(0.02)])[0]
        rmse[stamps] = float(np.mean(ws.joint_rmse(sim)))
        assert len(ws.joint_samples[0][0]) == (
            pytest.approx(3.6 * 46, rel=0.15) if stamps else 46 * 18)
    assert rmse[True] < 0.003  # quantization 0.24 deg, sensor noise
    assert rmse[False] > 10 * rmse[True]


@pytest.mark.slow
def test_recovers_true_parameters_on_the_round_robin_bus(tmp_path):
    """Acceptance (issue 12) on `hexpipe run --backend sim --bus lx115200` recordings (the
    robot's bus: joints up to ~120 ms stale, each with its read stamp): kp 10 %, torso mass
    10 %, friction 15 %, delay 5 ms, held-out RMSE within 1.3x the truth's; ~40 s."""
    from hexpipe.analysis import calibrate as C
    from hexpipe.analysis.replay import load_replay_model

    pfile = _true_params_file(tmp_path)
    logs = [_run_sim(tmp_path / f"run{s}.mcap", 8.0, seed=s, params=pfile) for s in (0, 1)]
    model, _ = load_replay_model("flat", 0, tmp_path, None)
    data = [_calibration_data(logs[0], model)]
    ws = C.WindowSim(model, data, C.choose_windows(data, 1.0, 6))
    res = C.fit(ws, C.parse_fit("kp,torso_mass,friction,delay"))
    v = res.table
    for k in ("kp_hip", "kp_knee", "kp_ankle"):
        assert v[k]["value"] == pytest.approx(0.72, rel=0.10)
    assert v["torso_mass"]["value"] == pytest.approx(1.2, rel=0.10)
    assert v["friction"]["value"] == pytest.approx(0.45, rel=0.15)
    assert abs(res.delay_s - 0.020) <= 0.005
    hd = [_calibration_data(logs[1], model)]
    hw = C.WindowSim(model, hd, C.choose_windows(hd, 1.0, 6))
    s_true, s_fit = hw.simulate([TRUE, res.params], [hw.controls(0.02), hw.controls(res.delay_s)])
    assert np.mean(hw.joint_rmse(s_fit)) <= 1.3 * np.mean(hw.joint_rmse(s_true))
