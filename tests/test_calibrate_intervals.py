"""calibrate's 95 % intervals (issue 12): residuals correlated inside a window must widen them
(window-cluster sandwich), and a direction the data do not constrain must not look certain."""

from __future__ import annotations

import numpy as np
import pytest

from hexpipe.analysis.calibrate import independent_sigma, window_robust_sigma


def _dataset(rng: np.random.Generator, windows: int = 20, n: int = 60, rho: float = 0.97):
    """A linear 'fit' with the structure of calibrate's: smooth regressors inside each window
    (a gait), AR(1) residuals that barely decorrelate within a window, windows independent."""
    blocks, rows, errs = [], [], []
    for _ in range(windows):
        t = np.linspace(0.0, 1.0, n)
        phase = rng.uniform(0, 2 * np.pi)
        rows.append(np.stack([np.sin(2 * np.pi * t + phase), np.ones(n)], axis=1))
        e = np.empty(n)
        e[0] = rng.normal()
        for k in range(1, n):
            e[k] = rho * e[k - 1] + np.sqrt(1 - rho ** 2) * rng.normal()
        errs.append(e)
        blocks.append(n)
    X, e = np.vstack(rows), np.concatenate(errs)
    theta = np.array([0.3, -0.1])
    y = X @ theta + 0.05 * e
    est = np.linalg.lstsq(X, y, rcond=None)[0]
    return X, X @ est - y, est, theta, blocks


def test_window_sandwich_covers_where_independent_intervals_do_not():
    rng = np.random.default_rng(0)
    hits = {"sandwich": 0, "independent": 0}
    trials = 300
    for _ in range(trials):
        J, r, est, theta, blocks = _dataset(rng)
        sig, q = window_robust_sigma(J, r, blocks)
        hits["sandwich"] += bool(abs(est[0] - theta[0]) <= q * sig[0])
        hits["independent"] += bool(abs(est[0] - theta[0]) <= 1.96 * independent_sigma(J, r)[0])
    # residuals correlated over a whole window: the classic interval claims 95 % and covers
    # far less; the sandwich (t quantile, 19 dof) comes close to its nominal 95 %
    assert hits["independent"] / trials < 0.6
    assert hits["sandwich"] / trials > 0.88


def test_independent_residuals_give_about_the_classic_interval():
    rng = np.random.default_rng(1)
    ratios = []
    for _ in range(50):
        J, r, *_, blocks = _dataset(rng, rho=0.0)
        ratios.append(window_robust_sigma(J, r, blocks)[0][0] / independent_sigma(J, r)[0])
    assert 0.8 < float(np.median(ratios)) < 1.25


def test_unconstrained_direction_is_infinitely_uncertain():
    rng = np.random.default_rng(2)
    J, r, *_, blocks = _dataset(rng)
    J = np.column_stack([J, np.zeros(len(r))])  # a parameter with no effect on the residuals
    for sig in (window_robust_sigma(J, r, blocks)[0], independent_sigma(J, r)):
        assert np.isinf(sig[2]) and np.all(np.isfinite(sig[:2]))
    # two parameters with the same effect: neither is identified on its own
    J2 = np.column_stack([J[:, 0], J[:, 0], J[:, 1]])
    sig, _ = window_robust_sigma(J2, r, blocks)
    assert np.isinf(sig[0]) and np.isinf(sig[1]) and np.isfinite(sig[2])
    # fewer than two windows: no estimate of the between-window spread
    assert np.isinf(window_robust_sigma(J[:, :2], r, [len(r)])[0]).all()


@pytest.mark.slow
def test_parameter_the_gait_does_not_excite_is_frozen(tmp_path):
    """A real fit: the ankles only hold position (ankle_rad 0), so their dry friction hardly
    shows; calibrate must freeze it at nominal, while kp_knee (excited) stays fitted. The
    independent-residual interval would have claimed frictionloss_ankle != 1 (measured: 0.89,
    classic [0.85, 0.93], sandwich [0.76, 1.04]). ~20 s of CPU."""
    from hexpipe.analysis import calibrate as C
    from hexpipe.analysis.replay import load_replay_model
    from hexpipe.analysis.sim_recording import record_sim_gait
    from hexpipe.logs import read_log
    from hexpipe.sim.params import PhysicalParams

    true = PhysicalParams(friction=0.45, torso_mass_scale=1.2, kp_scale=(0.72,) * 18)
    model_true, _ = load_replay_model("flat", 0, tmp_path, true)
    log = record_sim_gait(tmp_path / "a.mcap", duration_s=5.0, model=model_true, freq_hz=1.0,
                          positions_only=True, imu=False, ground_truth=False, ankle_rad=0.0)
    model, _ = load_replay_model("flat", 0, tmp_path, None)
    data = [C.prepare_for_calibration(read_log(str(log)), float(model.opt.timestep), 0.0)]
    ws = C.WindowSim(model, data, C.choose_windows(data, 1.0, 4))
    assert len(ws.windows) == 3
    res = C.fit(ws, C.parse_fit("kp_knee,frictionloss_ankle"), max_nfev=5)
    fl, kp = res.table["frictionloss_ankle"], res.table["kp_knee"]
    assert fl["frozen"] and fl["reason"] == "95 % interval covers the nominal"
    lo, hi = fl["ci95_independent"]
    assert not lo <= 1.0 <= hi  # the classic interval would not have frozen it
    assert res.params.kind_frictionloss_scale[2] == 1.0  # written at nominal
    assert not kp["frozen"] and kp["value"] == pytest.approx(0.72, rel=0.05)
