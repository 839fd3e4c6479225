"""Env, sensor, randomization configs and physical parameter sets are checked on load."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from hexpipe.errors import HexpipeError
from hexpipe.sim.params import PhysicalParams, load_params

REPO = Path(__file__).resolve().parents[1]


def test_train_refuses_a_bad_lin_vel_source_in_one_line(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("env: {sensors: {lin_vel_source: estimate}}\n")
    out = subprocess.run([sys.executable, "-m", "hexpipe.cli", "train", "--config", str(bad),
                          "--out", str(tmp_path / "run")], capture_output=True, text=True,
                         cwd=REPO, timeout=120)
    assert out.returncode != 0
    lines = [line for line in (out.stdout + out.stderr).splitlines() if line.strip()]
    assert len(lines) == 1 and "lin_vel_source" in lines[0] and "'estimate'" in lines[0]
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("env,key", [
    ({"episode_s": "abc"}, "episode_s"),
    ({"randomization": {"friction": "slippery"}}, "friction"),
    ({"randomization": {"obs_latency_steps": [-3, 1]}}, "obs_latency_steps"),
    ({"sensors": {"bus": "can"}}, "bus"),
    ({"sensors": {"preset": "lab"}}, "preset"),
    ({"control": {"policy_dt_s": 0.021}}, "policy_dt_s"),
])
def test_env_config_refusals_name_the_key(env, key):
    from hexpipe.sim.env import resolve_config

    with pytest.raises(HexpipeError, match=key):
        resolve_config(env)


@pytest.mark.parametrize("params,key", [
    ({"friction": "slippery"}, "friction"),
    ({"obs_latency_steps": -3}, "obs_latency_steps"),
    ({"obs_latency_steps": 1.5}, "obs_latency_steps"),
    ({"kp_scale": [1.0, 1.0]}, "kp_scale"),
    ({"link_mass_scale": [1.0] * 17}, "link_mass_scale"),
    ({"friction": float("inf")}, "friction"),
    ({"friction": -0.2}, "friction"),
    ({"fricton": 0.8}, "fricton"),
])
def test_parameter_files_are_validated(tmp_path, params, key):
    import yaml

    path = tmp_path / "set.yaml"
    path.write_text(yaml.safe_dump({"name": "x", "seed": 0, "index": 0, "params": params}))
    with pytest.raises(HexpipeError, match=key) as err:
        load_params(path)
    assert "\n" not in str(err.value)


def test_sampled_parameter_sets_round_trip():
    import numpy as np

    from hexpipe.sim.randomization import RandomizationConfig, sample_params

    p = sample_params(RandomizationConfig(), np.random.default_rng(0))
    assert isinstance(p, PhysicalParams) and len(p.kp_scale) == 18
    assert PhysicalParams.from_dict(p.to_dict()) == p


def test_old_sensor_sections_convert_once():
    from hexpipe.sim.env import resolve_config

    old = {"sensors": {"joint_quantization_rad": 0.0042, "quat_noise_rad": 0.005,
                       "lin_vel_source": "estimated"}}
    cfg = resolve_config(old)
    assert (cfg.sensors.preset, cfg.sensors.bus, cfg.sensors.lin_vel_source) == \
        ("train", "ideal", "estimated")
