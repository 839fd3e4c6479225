"""`hexpipe train --algo crossq` (sb3-contrib CrossQ): builds from the config, learns, saves a
zip that hexpipe's loader, eval and export read."""

import subprocess
import sys

import numpy as np
import pytest
import yaml

pytest.importorskip("sb3_contrib")

TINY = {"algo": "crossq",
        "crossq": {"learning_starts": 50, "batch_size": 32, "actor_net_arch": [32, 32],
                   "critic_net_arch": [32, 32]},
        "eval_every": 10_000, "checkpoint_every": 10_000, "eval_episodes": 1,
        "eval_episode_s": 0.5, "env": {"randomization": {"enabled": True}, "episode_s": 2.0}}


def test_crossq_config_builds_learns_and_round_trips(tmp_path):
    from sb3_contrib import CrossQ
    from stable_baselines3.common.vec_env import DummyVecEnv

    from hexpipe.config import from_dict
    from hexpipe.export.sb3_model import load_sb3_model, sb3_algorithm_name
    from hexpipe.learn.config import TrainConfig
    from hexpipe.learn.trainer import _build_model, make_env

    cfg = from_dict(TrainConfig, {**TINY, "terrain": "flat", "steps": 150}, "test")
    assert cfg.crossq.critic_net_arch == (32, 32) and cfg.crossq.policy_delay == 3
    vec = DummyVecEnv([lambda: make_env(cfg)])
    model = _build_model(cfg, vec)
    assert isinstance(model, CrossQ)
    from torch import nn

    widths = [m.out_features for m in model.policy.critic.q_networks[0].modules()
              if isinstance(m, nn.Linear)]
    assert widths == [32, 32, 1]  # the critic width we asked for
    model.learn(total_timesteps=150)
    assert model.num_timesteps == 150
    model.save(tmp_path / "model.zip")
    vec.close()
    assert sb3_algorithm_name(tmp_path / "model.zip") == "CrossQ"
    loaded = load_sb3_model(tmp_path / "model.zip")
    obs = np.linspace(-1, 1, 46, dtype=np.float32)
    a0, _ = model.predict(obs, deterministic=True)
    a1, _ = loaded.predict(obs, deterministic=True)
    assert a0.shape == (2,) and np.allclose(a0, a1, atol=1e-6)
    from hexpipe.analysis.rollout import load_policy  # what `hexpipe eval --policy` uses

    assert np.allclose(load_policy(tmp_path / "model.zip").act(obs), a0, atol=1e-6)


def test_unknown_algo_is_one_line_error(tmp_path):
    r = subprocess.run([sys.executable, "-m", "hexpipe.cli", "train", "--algo", "crossqq",
                        "--steps", "10", "--out", str(tmp_path / "r")],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert "unknown algo 'crossqq'" in r.stderr and "crossq" in r.stderr.split("use one of")[1]


@pytest.mark.slow
def test_crossq_cli_train_then_export_parity(tmp_path):
    cfg = tmp_path / "train.yaml"
    cfg.write_text(yaml.safe_dump(TINY))
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "hexpipe.cli", "train", "--terrain", "flat",
                        "--steps", "300", "--config", str(cfg), "--out", str(out),
                        "--no-progress"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert yaml.safe_load((out / "config.yaml").read_text())["algo"] == "crossq"
    r = subprocess.run([sys.executable, "-m", "hexpipe.cli", "export", str(out), "--out",
                        str(out / "policy.onnx"), "--terrain", "flat"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "parity OK" in r.stdout
