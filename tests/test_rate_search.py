"""hexpipe.analysis.rate_search: the gait-rate search behind the "tuned CPG + hold" baseline."""

import pytest

from hexpipe.analysis.rate_search import RATE_QUANTUM_CPM, tune_rate
from hexpipe.errors import HexpipeError


def test_proportional_speed_is_found_in_two_measurements():
    calls = []

    def speed(rate):  # low grass's open loop: 0.121 m/s at 60 cycles/min, ~proportional
        calls.append(rate)
        return 0.121 * rate / 60.0

    got = tune_rate(speed, 60.0, 0.1)
    assert calls[0] == 60.0 and len(calls) == 2
    assert got["rate_cpm"] == pytest.approx(49.5)  # 60 * 0.1 / 0.121 = 49.6, on the 0.5 grid
    assert abs(got["speed_mps"] - 0.1) <= 0.002
    assert got["tried"] == [[60.0, pytest.approx(0.121)], [49.5, pytest.approx(0.121 * 49.5 / 60)]]


def test_a_curved_speed_needs_the_secant_and_ends_on_the_grid():
    def speed(rate):  # stride shortens at high rates: not proportional
        return 0.004 * rate - 0.00003 * rate ** 2

    got = tune_rate(speed, 60.0, 0.1, tol_mps=0.0005, max_evals=8)
    assert len(got["tried"]) >= 3
    assert abs(got["speed_mps"] - 0.1) <= 0.0005
    assert got["rate_cpm"] % RATE_QUANTUM_CPM == 0


def test_the_closest_rate_is_kept_when_the_tolerance_cannot_be_met():
    def speed(rate):  # a step: no rate walks within 2 mm/s of the target
        return 0.08 if rate < 50 else 0.12

    got = tune_rate(speed, 60.0, 0.1, max_evals=5)
    assert got["speed_mps"] in (0.08, 0.12)
    assert 1 < len(got["tried"]) <= 5
    assert len({r for r, _ in got["tried"]}) == len(got["tried"])  # never the same rate twice


def test_a_gait_that_walks_nowhere_is_one_line():
    with pytest.raises(HexpipeError, match="walks 0.000 m/s"):
        tune_rate(lambda rate: 0.0, 60.0, 0.1)


def test_the_open_loop_baseline_is_the_gait_at_its_nominal_rate(tmp_path):
    """scripts/open_loop_config.py: a model on the gait's own rate is its own open-loop config
    (nothing written, a stale open_loop.yaml removed); one trained on another rate gets
    open_loop.yaml, its env with only the rate set back (issue 11's baseline)."""
    import yaml
    from script_module import load_script

    from hexpipe.analysis.rate_search import config_at_rate, gait_nominal_rate_cpm

    script = load_script("open_loop_config")
    env = {"cpg": {"gait": "tripod", "rate_cpm": 60.0}, "reward": {"lambda_v": 7.0},
           "action_mapping": {"filter_alpha": 0.1, "heading_gain": 0.5}}
    model = tmp_path / "m"
    model.mkdir()
    (model / "config.yaml").write_text(yaml.safe_dump({"terrain": "low-grass",
                                                       "resolved_env": env}))
    (model / "open_loop.yaml").write_text("stale")
    assert gait_nominal_rate_cpm(env) == 60.0
    assert script.open_loop_config(model) == model / "config.yaml"
    assert not (model / "open_loop.yaml").exists()

    trained = config_at_rate({"terrain": "low-grass", "resolved_env": env}, 52.0)
    assert trained["resolved_env"] == {**env, "cpg": {"gait": "tripod", "rate_cpm": 52.0}}
    assert env["cpg"]["rate_cpm"] == 60.0  # the input is not changed
    (model / "config.yaml").write_text(yaml.safe_dump({**trained, "seed": 2}))
    out = script.open_loop_config(model)
    assert out == model / "open_loop.yaml"
    got = yaml.safe_load(out.read_text())
    assert got["resolved_env"] == env and got["terrain"] == "low-grass"
    assert got["open_loop"] == {"nominal_rate_cpm": 60.0, "model_rate_cpm": 52.0,
                                "by": "scripts/open_loop_config.py"}
