"""The shipped policies: their files are consistent, and (slow) their metrics reproduce."""

import json
from pathlib import Path

import pytest
import yaml

MODELS = Path(__file__).resolve().parents[1] / "models"
TERRAINS = ("low-grass", "rocky", "tall-grass")


@pytest.mark.parametrize("terrain", TERRAINS)
def test_shipped_model_files_and_acceptance(terrain):
    folder = MODELS / terrain
    for name in ("policy.zip", "config.yaml", "metrics.json", "open_loop_metrics.json",
                 "learning_curve.png", "policy.onnx"):
        assert (folder / name).is_file(), name
    cfg = yaml.safe_load((folder / "config.yaml").read_text())
    assert cfg["terrain"] == terrain and cfg["algo"] == "sac" and cfg["controller"] == "cpg"
    policy = json.loads((folder / "metrics.json").read_text())
    open_loop = json.loads((folder / "open_loop_metrics.json").read_text())
    assert policy["episodes"] >= 5 and policy["terrain"] == terrain
    # The acceptance criteria of the training issue.
    assert policy["mean_episode_reward"] > open_loop["mean_episode_reward"]
    assert abs(policy["mean_forward_speed"] - 0.1) <= 0.03
    assert policy["max_lateral_deviation_m"] < open_loop["max_lateral_deviation_m"]
    assert policy["falls"] == 0


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="the models trained before the one simulated robot "
                   "(sensor model, bus model, attitude filter); docs/method.md gives their "
                   "metrics now. Drop this mark when the policies are retrained.")
@pytest.mark.parametrize("terrain", TERRAINS)
def test_shipped_metrics_reproduce_from_the_committed_policy(terrain, tmp_path):
    from hexpipe.stages import eval as stage

    committed = json.loads((MODELS / terrain / "metrics.json").read_text())
    fresh = stage.run(terrain, MODELS / terrain, False, episodes=committed["episodes"],
                      seed=committed["seed"], out=tmp_path, progress=False)
    for key in ("mean_episode_reward", "mean_forward_speed", "max_lateral_deviation_m"):
        assert fresh[key] == pytest.approx(committed[key], rel=1e-6, abs=1e-9), key
