"""The one report module of compare and calibrate (hexpipe.analysis.report, issue 12):
interactive overlays, residuals per joint and a headline that names a known injected gap."""

from __future__ import annotations

import html as html_lib
import json
import re

import numpy as np
import pytest

from hexpipe.analysis import report as R
from hexpipe.analysis.trajectory import Trajectory
from hexpipe.sim.params import PhysicalParams

KNEE_KP = 0.6  # the injected gap: the logged robot's knee servos are 40 % softer


@pytest.fixture(scope="module")
def knee_logs(tmp_path_factory):
    """Two sim recordings (positions-only joint states, commands, IMU) of the tripod gait with
    the knees' kp scaled by KNEE_KP, everything else nominal."""
    from hexpipe.analysis.replay import load_replay_model
    from hexpipe.analysis.sim_recording import record_sim_gait

    tmp = tmp_path_factory.mktemp("knee")
    kp = tuple(KNEE_KP if j % 3 == 1 else 1.0 for j in range(18))
    model, _ = load_replay_model("flat", 0, tmp, PhysicalParams(kp_scale=kp))
    out = {}
    for name, f in (("fit", 1.0), ("hold", 1.2)):
        out[name] = record_sim_gait(tmp / f"{name}.mcap", duration_s=3.0, model=model,
                                    freq_hz=f, latency_steps=0, positions_only=True, imu=True,
                                    ground_truth=False, ankle_rad=0.3)
    return out


def _headline(doc: str) -> list[str]:
    m = re.search(r"<div class='headline' id='headline'>(.*?)</div>", doc, re.S)
    assert m, "no headline section"
    return [html_lib.unescape(re.sub(r"<[^>]+>", "", li))
            for li in re.findall(r"<li>(.*?)</li>", m.group(1), re.S)]


def _offline(doc: str) -> None:
    assert not re.search(r"<(script|link|img)[^>]+(src|href)\s*=\s*[\"']?https?:", doc)
    assert doc.count("<script type='text/javascript'>") == 1  # plotly.js, once


def _figure_titles(doc: str) -> list[str]:
    return [json.loads(f'"{t}"') for t in re.findall(r'"title":\{"text":"((?:[^"\\]|\\.)+)"', doc)]


def test_compare_report_names_the_soft_knees(knee_logs, tmp_path):
    from hexpipe.stages.compare import CompareConfig, run

    out = tmp_path / "cmp"
    run(CompareConfig(log=str(knee_logs["hold"]), out=str(out), terrain="flat"))
    doc = (out / "report.html").read_text()
    _offline(doc)
    items = _headline(doc)
    assert items and items[0].startswith("knee joints"), items
    assert "kp_knee below nominal" in items[0] and "trail" in items[0], items[0]
    assert not any(i.startswith(("hip joints", "ankle joints")) for i in items), items
    titles = " | ".join(_figure_titles(doc))
    for t in ("Joint angles, real vs sim", "Residual real − sim", "Body rates and attitude",
              "per joint: RMSE"):
        assert t in titles, (t, titles)
    for joint in ("LF_knee", "RR_ankle"):  # one subplot per joint
        assert f'"text":"{joint}"' in doc
    assert '"label":"whole log"' in doc  # the zoom buttons
    for png in ("joints_left", "joints_right", "stability", "speed", "path"):
        assert (out / f"{png}.png").is_file()  # the PNG outputs stay
    assert (out / "metrics.json").is_file()


def test_calibrate_report_explains_the_gap_by_kp_knee(knee_logs, tmp_path):
    from hexpipe.stages.calibrate import CalibrateConfig, run

    out = tmp_path / "cal"
    s = run(CalibrateConfig((str(knee_logs["fit"]),), str(out), holdout=str(knee_logs["hold"]),
                            fit="kp_knee,kp_hip", max_windows=1, max_nfev=3))
    doc = (out / "report.html").read_text()
    _offline(doc)
    items = _headline(doc)
    assert items[0].startswith("knee joints") and "kp_knee" in items[0], items
    assert s["attribution"]["kp_knee"] > 0.8  # kp_knee alone gives most of the fit's gain
    assert s["parameters"]["kp_knee"]["value"] == pytest.approx(KNEE_KP, rel=0.1)
    titles = " | ".join(_figure_titles(doc))
    for t in ("Log vs before (nominal) vs after (calibrated), fit windows", "Gyro and tilt",
              "Joint RMSE over the fit windows", "Held-out joint RMSE",
              "Whole held-out log"):
        assert t in titles, (t, titles)
    assert "hexpipe compare&#x27;s metrics of the whole held-out log" in doc or \
        "hexpipe compare's metrics of the whole held-out log" in doc
    for name in ("overlay.png", "residuals.png", "calibration.yaml"):
        assert (out / name).is_file()
    assert "report_s" in json.loads((out / "calibration.json").read_text())["timing_s"]


def _traj(t, q) -> Trajectory:
    n = len(t)
    return Trajectory(t_s=t, quat_wxyz=np.tile([1.0, 0, 0, 0], (n, 1)),
                      ang_vel_body_radps=np.zeros((n, 3)), joint_pos_rad=q)


@pytest.mark.parametrize("case", ["lag", "gain", "offset"])
def test_findings_name_the_cause(case):
    """Synthetic joint angles: one kind differs by a lag, a gain or an offset; the headline
    names that kind, that quantity and the parameter (or the servo zero) behind it."""
    t = np.arange(0, 10, 0.01)
    phase = np.arange(18) * 0.3
    sim = 0.3 * np.sin(2 * np.pi * 1.0 * t[:, None] + phase)
    real = sim.copy()
    kind = {"lag": 1, "gain": 2, "offset": 0}[case]  # knee, ankle, hip
    cols = np.arange(kind, 18, 3)
    if case == "lag":
        real[:, cols] = 0.3 * np.sin(2 * np.pi * (t[:, None] - 0.03) + phase[cols])
    elif case == "gain":
        real[:, cols] *= 0.8
    else:
        real[:, cols] += 0.03
    f = R.compare_findings({}, _traj(t, real), _traj(t, sim), None)
    assert len(f) == 1, [x.to_dict() for x in f]
    name = ("hip", "knee", "ankle")[kind]
    assert f[0].where == f"{name} joints"
    text = f[0].what + " " + f[0].explain
    expect = {"lag": ["trail", "30 ms", "kp_knee below nominal"],
              "gain": ["20 % less", "kp_ankle below nominal"],
              "offset": ["constant offset", "servo zero"]}[case]
    for e in expect:
        assert e in text, (e, text)
    assert ("robot calibrate" if case == "offset" else f"--fit kp_{name}") in f[0].action


def test_report_window_buttons_and_stride():
    """Long series are strided to MAX_POINTS; the zoom menu has short windows + whole log."""
    t = np.arange(0, 100, 0.005)  # 20000 samples
    q = np.zeros((len(t), 18))
    fig = R.joint_figure([R.Series("real", t, q)], "x", windows=R.log_windows(t[0], t[-1]),
                         initial=0)
    assert all(len(tr.x) <= R.MAX_POINTS for tr in fig.data) and len(fig.data) == 18
    labels = [b.label for b in fig.layout.updatemenus[0].buttons]
    assert labels[0] == "0-4 s" and labels[-1] == "whole log"
    assert list(fig.layout.xaxis.range) == [0.0, R.ZOOM_S]
    doc = R.Html("t").figure(fig).render()
    _offline(doc)
