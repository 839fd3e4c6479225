"""Excitation recordings (`hexpipe run --excite`): the signals and a sim-backend recording."""

from __future__ import annotations

import numpy as np
import pytest

from hexpipe.control.excitation import (
    ExcitationDriver,
    band_for,
    fade,
    make_spec,
    match_joints,
    multisine_freqs,
    signal,
)
from hexpipe.errors import HexpipeError
from hexpipe.robot.names import JOINT_NAMES
from hexpipe.robot.spec import JETHEXA

DT = 0.02


def _spectrum(x: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    power = np.abs(np.fft.rfft(x)) ** 2
    return np.fft.rfftfreq(len(x), dt), power


@pytest.mark.parametrize("kind", ["chirp", "multisine"])
def test_signal_is_bounded_faded_and_in_band(kind):
    spec = make_spec(kind, "knee", 0.2, 40.0, JOINT_NAMES)
    t = np.arange(0.0, spec.seconds + 1.0, DT)
    s = signal(spec, t)
    assert np.max(np.abs(s)) <= 1.0 + 1e-9 and np.max(np.abs(s)) > 0.8
    # starts and ends at zero with zero slope (raised-cosine fade), zero after the end
    assert abs(s[0]) < 1e-12 and abs(s[1]) < 1e-3 and np.all(np.abs(s[t >= spec.seconds]) < 1e-9)
    assert np.max(np.abs(np.diff(s[: int(spec.fade_s / DT)]))) < 0.1
    f, p = _spectrum(s, DT)
    in_band = (f >= 0.8 * spec.f_min_hz) & (f <= 1.2 * spec.f_max_hz)
    assert p[in_band].sum() / p.sum() > 0.95
    # both ends of the band are excited, not only the middle
    lo = (f >= spec.f_min_hz) & (f < 2 * spec.f_min_hz)
    hi = (f > spec.f_max_hz / 2) & (f <= 1.2 * spec.f_max_hz)
    assert p[lo].sum() / p.sum() > 0.02 and p[hi].sum() / p.sum() > 0.02


def test_multisine_lines_are_harmonics_in_band():
    spec = make_spec("multisine", "*", 0.1, 20.0, JOINT_NAMES)
    freqs = multisine_freqs(spec)
    assert len(freqs) >= 8 and freqs[0] == pytest.approx(spec.f_min_hz)
    assert freqs[-1] <= spec.f_max_hz + 1e-9
    np.testing.assert_allclose(freqs / spec.f_min_hz, np.round(freqs / spec.f_min_hz))


def test_fade_window():
    w = fade(np.array([-1.0, 0.0, 0.5, 1.0, 5.0, 9.0, 10.0, 11.0]), 10.0, 1.0)
    np.testing.assert_allclose(w, [0, 0, 0.5, 1, 1, 1, 0, 0], atol=1e-12)


def test_band_respects_the_rate_clamp():
    for a in (0.05, 0.2, 0.5):
        f0, f1 = band_for(a, 5.0)
        assert f0 < f1 <= 3.0 and a * 2 * np.pi * f1 <= 0.8 * 5.0 + 1e-9
    assert band_for(0.1)[1] == 3.0


def test_joint_patterns():
    assert [JOINT_NAMES[i] for i in match_joints("knee_*", JOINT_NAMES)] == \
        [f"{leg}_knee" for leg in ("LF", "RF", "LM", "RM", "LR", "RR")]
    assert [JOINT_NAMES[i] for i in match_joints("RF_*", JOINT_NAMES)] == \
        ["RF_hip", "RF_knee", "RF_ankle"]
    assert [JOINT_NAMES[i] for i in match_joints("LF_hip,RR_ankle", JOINT_NAMES)] == \
        ["LF_hip", "RR_ankle"]
    assert [JOINT_NAMES[i] for i in match_joints("L[FM]_ank.*", JOINT_NAMES)] == \
        ["LF_ankle", "LM_ankle"]
    assert len(match_joints("*", JOINT_NAMES)) == 18
    with pytest.raises(HexpipeError, match="matches no joint"):
        match_joints("elbow_*", JOINT_NAMES)
    with pytest.raises(HexpipeError, match="not known"):
        make_spec("square", "*", 0.1, 10.0, JOINT_NAMES)


def test_driver_moves_only_the_named_joints():
    spec = make_spec("chirp", "RF_*", 0.3, 10.0, JOINT_NAMES)
    drv = ExcitationDriver(spec, JETHEXA.home_joint_rad, JOINT_NAMES)
    drv.reset()
    q = np.array([drv.step(DT) for _ in range(600)])
    moved = np.ptp(q, axis=0) > 1e-6
    assert [JOINT_NAMES[i] for i in np.flatnonzero(moved)] == ["RF_hip", "RF_knee", "RF_ankle"]
    dev = np.abs(q - JETHEXA.home_joint_rad)
    assert dev.max() <= 0.3 + 1e-9 and dev.max() > 0.25
    np.testing.assert_allclose(q[0], JETHEXA.home_joint_rad)
    np.testing.assert_allclose(q[-1], JETHEXA.home_joint_rad)


def test_sim_excitation_recording_reads_back(tmp_path):
    from typer.testing import CliRunner

    from hexpipe.cli import app
    from hexpipe.logs.reader import read_log

    rec = tmp_path / "excite.mcap"
    res = CliRunner().invoke(app, ["run", "--backend", "sim", "--fast", "--excite", "multisine",
                                   "--joints", "*_knee", "--amplitude-rad", "0.15",
                                   "--seconds", "4", "--record", str(rec)])
    assert res.exit_code == 0, res.output
    assert "end: duration" in res.output and "trips: none" in res.output
    log = read_log(rec)
    assert log.commands is not None and log.imu is not None
    cmd = log.commands.position
    knees = [i for i, n in enumerate(JOINT_NAMES) if n.endswith("_knee")]
    others = [i for i in range(18) if i not in knees]
    assert np.all(np.ptp(cmd[:, knees], axis=0) > 0.15)  # they follow the signal (+-0.15)
    assert np.ptp(cmd[:, others], axis=0).max() < 1e-9  # the others hold the stand pose
    # the commands are stand pose + A * signal(t), tick by tick
    meta = log.metadata
    spec_d = meta["hexpipe.excitation"]
    assert spec_d["kind"] == "multisine" and spec_d["joints"] == [JOINT_NAMES[i] for i in knees]
    assert meta["hexpipe.run"]["excitation"]["amplitude_rad"] == pytest.approx(0.15)
    spec = make_spec("multisine", "*_knee", 0.15, 4.0, JOINT_NAMES)
    n = int(round(4.0 / DT))
    want = JETHEXA.home_joint_rad[knees] + 0.15 * signal(spec, np.arange(n) * DT)[:, None]
    np.testing.assert_allclose(cmd[:n, knees], want, atol=1e-6)
    # the measured knees move too (joint states follow the commands)
    assert np.all(np.ptp(log.joints.position[:, knees], axis=0) > 0.1)


def test_cli_excite_errors(tmp_path):
    from typer.testing import CliRunner

    from hexpipe.cli import app

    base = ["run", "--backend", "sim", "--fast", "--excite", "chirp"]
    for extra, msg in ((["--joints", "wing_*"], "matches no joint"),
                       (["--amplitude-rad", "2"], "--amplitude-rad"),
                       (["--seconds", "1"], "--seconds"),
                       (["--duration", "3"], "drop --duration"),
                       (["--open-loop"], "drop --policy")):
        res = CliRunner().invoke(app, base + extra)
        assert res.exit_code == 2, (extra, res.output)
        assert msg in res.output and len(res.output.strip().splitlines()) == 1


def test_excitation_drives_the_hiwonder_backend_on_the_emulated_bus():
    """The robot path: the driver's targets reach the emulated servos through the safety
    layer; only the three RF servos move, the others hold (2 s, real time)."""
    from hexpipe.control.estimator import BodyVelocityEstimator
    from hexpipe.runtime.emulators.fake_mpu6050 import FakeMPU6050
    from hexpipe.runtime.emulators.servo_bus_emulator import ServoBusEmulator
    from hexpipe.runtime.hiwonder.backend import open_hiwonder
    from hexpipe.runtime.loop import ControlLoop
    from hexpipe.runtime.safety import SafetyConfig, SafetyLayer

    spec = make_spec("chirp", "RF_*", 0.2, 2.0, JOINT_NAMES)
    driver = ExcitationDriver(spec, JETHEXA.home_joint_rad, JOINT_NAMES)
    with ServoBusEmulator(n=18) as emu:
        backend = open_hiwonder(emu.port, FakeMPU6050(accel_noise_g=0.002, gyro_noise_dps=0.05,
                                                     seed=1))
        ids = sorted(emu.servos)
        targets: list[list[float]] = []
        safety = SafetyConfig(stand_down_s=0.5, stale_timeout_s=0.5)
        loop = ControlLoop(backend, driver, SafetyLayer(safety, JETHEXA.home_joint_rad),
                           BodyVelocityEstimator(0.02), rate_hz=50.0, nominal_rate_cpm=0.0,
                           duration_s=2.0, realtime=True,
                           on_tick=lambda *_: targets.append([emu.target(i) for i in ids]))
        result = loop.run()
    assert result.end_reason == "duration" and not result.safety["trips"]
    # The emulated servos start at centre: the rate clamp brings them to the stand pose in
    # ~0.35 s (the fade-in is 0.5 s); from then on only the RF servos move.
    t = np.array(targets)
    assert len(t) >= 90
    moved = np.ptp(t[40:], axis=0) > 1.0  # servo units (0.24 deg)
    assert moved.sum() == 3, moved
    assert np.ptp(t[40:], axis=0).max() > 20  # 0.2 rad is ~48 units
