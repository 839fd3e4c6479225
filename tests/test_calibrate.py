"""hexpipe calibrate: windows, fit, outputs, bad input (issue 12)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hexpipe.analysis import calibrate as C
from hexpipe.errors import HexpipeError
from hexpipe.sim.params import PhysicalParams, load_params

TRUE = PhysicalParams(friction=0.45, torso_mass_scale=1.2, kp_scale=(0.72,) * 18)


def _record(path: Path, seconds: float, params=TRUE, latency=1, imu=True, freq=1.0,
            ankle=0.3) -> Path:
    from hexpipe.analysis.replay import load_replay_model
    from hexpipe.analysis.sim_recording import record_sim_gait

    model, _ = load_replay_model("flat", 0, path.parent, params)
    return record_sim_gait(path, duration_s=seconds, model=model, freq_hz=freq,
                           latency_steps=latency, positions_only=True, imu=imu,
                           ground_truth=False, ankle_rad=ankle)


def _cli(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hexpipe.cli", "calibrate", *args],
                          capture_output=True, text=True, timeout=300)


def test_parse_fit_groups_and_unknown():
    assert C.parse_fit("kp,delay") == ["kp_hip", "kp_knee", "kp_ankle", "delay"]
    assert "torso_mass" in C.parse_fit(None)
    with pytest.raises(HexpipeError, match="unknown parameter 'kpp'"):
        C.parse_fit("kpp")


def test_per_kind_params_reach_the_model():
    from hexpipe.robot.mjcf import load_model
    from hexpipe.sim.randomization import NominalModel, apply_params

    m = load_model()
    nom = NominalModel(m)
    dof = m.jnt_dofadr[m.joint("LF_knee").id]
    arm0 = float(m.dof_armature[dof])
    apply_params(m, C.to_params({"armature_knee": 2.0, "damping_knee": 3.0}), nom)
    assert m.dof_armature[dof] == pytest.approx(2.0 * arm0)
    apply_params(m, None, nom)
    assert m.dof_armature[dof] == pytest.approx(arm0)


def test_no_imu_fits_joints_only(tmp_path):
    from hexpipe.stages.calibrate import CalibrateConfig, run

    log = _record(tmp_path / "noimu.mcap", 3.0, imu=False, latency=0)
    s = run(CalibrateConfig((str(log),), str(tmp_path / "out"), fit="kp_knee,torso_mass",
                            max_windows=1, max_nfev=3))
    assert s["parameters"]["torso_mass"]["frozen"]
    assert "no IMU" in s["parameters"]["torso_mass"]["reason"]
    assert any("no IMU" in n for n in s["notes"])
    assert s["parameters"]["kp_knee"]["fitted"]
    assert load_params(tmp_path / "out" / "calibration.yaml").torso_mass_scale == 1.0


def test_cli_outputs_load_as_params(tmp_path):
    log = _record(tmp_path / "a.mcap", 3.0, latency=0)
    hold = _record(tmp_path / "h.mcap", 3.0, latency=0, freq=1.2)
    out = tmp_path / "cal"
    r = _cli(str(log), "--terrain", "flat", "--out", str(out), "--holdout", str(hold),
             "--fit", "kp", "--max-windows", "1", "--max-nfev", "4")
    assert r.returncode == 0, r.stderr
    for name in ("calibration.yaml", "calibration.json", "report.html", "overlay.png",
                 "residuals.png"):
        assert (out / name).is_file()
    p = load_params(out / "calibration.yaml")
    doc = json.loads((out / "calibration.json").read_text())
    assert set(doc["parameters"]) == {"kp_hip", "kp_knee", "kp_ankle"}
    for v in doc["parameters"].values():
        assert {"value", "ci95", "frozen", "reason", "nominal"} <= set(v)
    ho = doc["holdout"]
    # the truth has kp x0.72: fitting kp alone must already beat the nominal model
    assert ho["mean_joint_rmse_rad_after"] < ho["mean_joint_rmse_rad_before"]
    assert min(p.kp_scale) < 1.0
    assert ho["compare_after"]["mean_joint_rmse_rad"] < ho["compare_before"]["mean_joint_rmse_rad"]
    # compare --params loads it
    c = subprocess.run([sys.executable, "-m", "hexpipe.cli", "compare", str(hold), "--terrain",
                        "flat", "--params", str(out / "calibration.yaml"), "--out",
                        str(tmp_path / "cmp")], capture_output=True, text=True, timeout=300)
    assert c.returncode == 0, c.stderr
    # run --backend sim --params loads it
    c = subprocess.run([sys.executable, "-m", "hexpipe.cli", "run", "--backend", "sim",
                        "--open-loop", "--duration", "0.5", "--fast", "--params",
                        str(out / "calibration.yaml")], capture_output=True, text=True,
                       timeout=300)
    assert c.returncode == 0, c.stderr
    # eval --params loads it (the one episode runs with it)
    c = subprocess.run([sys.executable, "-m", "hexpipe.cli", "eval", "--terrain", "flat",
                        "--open-loop", "--episodes", "1", "--episode-s", "1", "--params",
                        str(out / "calibration.yaml"), "--out", str(tmp_path / "ev")],
                       capture_output=True, text=True, timeout=300)
    assert c.returncode == 0, c.stderr
    # an existing --out is refused in one line, nothing touched
    before = (out / "calibration.yaml").read_bytes()
    r = _cli(str(log), "--out", str(out), "--fit", "kp")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "--force" in r.stderr
    assert (out / "calibration.yaml").read_bytes() == before


def _no_commands(path: Path) -> Path:
    from hexpipe.logs import topics
    from hexpipe.logs.recorder import McapRecorder
    from hexpipe.robot.names import JOINT_NAMES

    with McapRecorder(path) as rec:
        for i in range(100):
            rec.write_joint_state(topics.JOINT_STATES, i * 20_000_000, JOINT_NAMES,
                                  np.zeros(18) + 0.01 * np.sin(i / 5))
    return path


@pytest.mark.parametrize("case", ["fit", "missing", "short", "nocmd", "terrain"])
def test_bad_input_one_line(tmp_path, case):
    if case == "terrain":  # a sim run records its terrain (flat); --terrain rocky must not pass
        log = tmp_path / "s.mcap"
        r = subprocess.run([sys.executable, "-m", "hexpipe.cli", "run", "--backend", "sim",
                            "--open-loop", "--duration", "0.5", "--fast", "--record", str(log)],
                           capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
    elif case == "nocmd":
        log = _no_commands(tmp_path / "s.mcap")
    else:
        log = _record(tmp_path / "s.mcap", 1.5 if case == "short" else 3.0, latency=0)
    args = {"fit": [str(log), "--fit", "kp,nope"], "missing": [str(tmp_path / "x.mcap")],
            "short": [str(log), "--fit", "kp"], "nocmd": [str(log), "--fit", "kp"],
            "terrain": [str(log), "--terrain", "rocky"]}[case]
    r = _cli(*args, "--out", str(tmp_path / "o"))
    assert r.returncode == 2, r.stderr
    assert r.stderr.startswith("error:") and r.stderr.count("\n") == 1
    assert not (tmp_path / "o").exists()


def _assert_recovers_true(res) -> None:
    """The issue's tolerances: kp 10 %, torso mass 10 %, friction 15 %, delay 5 ms."""
    v = res.table
    for k in ("kp_hip", "kp_knee", "kp_ankle"):
        assert v[k]["value"] == pytest.approx(0.72, rel=0.10)
    assert v["torso_mass"]["value"] == pytest.approx(1.2, rel=0.10)
    assert v["friction"]["value"] == pytest.approx(0.45, rel=0.15)
    assert abs(res.delay_s - 0.020) <= 0.005


def _assert_holdout_close_to_true(hw, true, res) -> None:
    """Held-out joint RMSE of the calibrated model within 1.3x that of the true parameters."""
    s_true, s_fit = hw.simulate([true, res.params], [hw.controls(0.02), hw.controls(res.delay_s)])
    assert np.mean(hw.joint_rmse(s_fit)) <= 1.3 * np.mean(hw.joint_rmse(s_true))


@pytest.mark.slow
def test_recovers_true_parameters(tmp_path):
    """Acceptance (issue 12): values outside the default randomization ranges (friction 0.45,
    kp x0.72, torso mass x1.2, one tick of action latency), positions-only joint states,
    commands and IMU; ~2 min on a shared 2-core machine."""
    from hexpipe.analysis.replay import load_replay_model

    logs = [_record(tmp_path / f"l{i}.mcap", 8.0, freq=f) for i, f in enumerate((0.9, 1.1))]
    hold = _record(tmp_path / "h.mcap", 6.0, freq=1.0)
    model, _ = load_replay_model("flat", 0, tmp_path, None)
    dt = float(model.opt.timestep)
    from hexpipe.logs import read_log

    data = [C.prepare_for_calibration(read_log(str(p)), dt, 0.0) for p in logs]
    ws = C.WindowSim(model, data, C.choose_windows(data, 1.0, 6))
    res = C.fit(ws, C.parse_fit("kp,torso_mass,friction,delay"), max_nfev=30)
    _assert_recovers_true(res)
    hd = [C.prepare_for_calibration(read_log(str(hold)), dt, 0.0)]
    hw = C.WindowSim(model, hd, C.choose_windows(hd, 1.0, 6))
    true = PhysicalParams(**{**TRUE.to_dict(), "action_latency_steps": 1})
    _assert_holdout_close_to_true(hw, true, res)


@pytest.mark.slow
def test_recovers_from_sim_backend_recordings(tmp_path):
    """The same acceptance on `hexpipe run --backend sim` recordings (CPG gait, sensor noise,
    quantization, IMU DLPF, servo ramp; `--bus ideal`; the round-robin bus with its per-joint
    read stamps: tests/test_joint_read_stamps.py); ~1-2 min."""
    import yaml

    from hexpipe.analysis.replay import load_replay_model
    from hexpipe.stages.calibrate import CalibrateConfig, _load

    true = PhysicalParams(**{**TRUE.to_dict(), "action_latency_steps": 1})
    pfile = tmp_path / "true.yaml"
    pfile.write_text(yaml.safe_dump({"params": {"friction": 0.45, "torso_mass_scale": 1.2,
                                                "kp_scale": [0.72] * 18,
                                                "action_latency_steps": 1}}))
    logs = []
    for seed in (0, 1):
        log = tmp_path / f"run{seed}.mcap"
        r = subprocess.run([sys.executable, "-m", "hexpipe.cli", "run", "--backend", "sim",
                            "--open-loop", "--duration", "8", "--fast", "--bus", "ideal",
                            "--seed", str(seed), "--params", str(pfile), "--record", str(log)],
                           capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
        logs.append(log)
    model, _ = load_replay_model("flat", 0, tmp_path, None)
    cfg = CalibrateConfig((str(logs[0]),), str(tmp_path / "o"))
    data = [_load(str(logs[0]), cfg, float(model.opt.timestep))]
    ws = C.WindowSim(model, data, C.choose_windows(data, 1.0, 6))
    res = C.fit(ws, C.parse_fit("kp,torso_mass,friction,delay"))
    _assert_recovers_true(res)
    hd = [_load(str(logs[1]), cfg, float(model.opt.timestep))]
    hw = C.WindowSim(model, hd, C.choose_windows(hd, 1.0, 6))
    _assert_holdout_close_to_true(hw, true, res)
