"""Domain randomization centred on a calibrated parameter set (`hexpipe train --params FILE`,
config key `env.randomization.center`): ranges keep their widths relative to the centre."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import yaml

from hexpipe.config import from_dict, to_dict
from hexpipe.errors import HexpipeError
from hexpipe.sim.params import PhysicalParams
from hexpipe.sim.randomization import RandomizationConfig, sample_params

CENTRE = PhysicalParams(friction=0.45, torso_mass_scale=1.2, kp_scale=(0.72,) * 18,
                        kind_damping_scale=(1.5, 0.8, 1.1), action_latency_steps=1)


def _draws(cfg: RandomizationConfig, n: int = 200) -> list[PhysicalParams]:
    rng = np.random.default_rng(3)
    return [sample_params(cfg, rng) for _ in range(n)]


def test_centred_ranges_keep_their_relative_widths():
    base = RandomizationConfig()
    plain = _draws(base)
    moved = _draws(RandomizationConfig(center=CENTRE))
    for p, c in zip(plain, moved):  # the same draws, moved onto the centre
        np.testing.assert_allclose(c.kp_scale, np.asarray(p.kp_scale) * 0.72)
        assert c.friction == pytest.approx(p.friction * 0.45)  # nominal foot friction is 1
        assert c.torso_mass_scale == pytest.approx(p.torso_mass_scale * 1.2)
        assert c.action_latency_steps == p.action_latency_steps + 1
        assert c.kind_damping_scale == pytest.approx((1.5, 0.8, 1.1))
        assert c.damping_scale == p.damping_scale and c.terrain_seed == p.terrain_seed
    kp = np.array([c.kp_scale for c in moved])
    lo, hi = base.kp_scale
    assert 0.72 * lo <= kp.min() < 0.72 * (lo + 0.02) and 0.72 * (hi - 0.02) < kp.max() <= 0.72 * hi
    assert {c.action_latency_steps for c in moved} == {1, 2}
    fr = np.array([c.friction for c in moved])
    assert 0.45 * 0.5 <= fr.min() and fr.max() <= 0.45 * 1.25
    # the nominal centre changes nothing; disabled randomization gives the centre itself
    assert _draws(RandomizationConfig(center=PhysicalParams()), 20) == plain[:20]
    off = RandomizationConfig(enabled=False, center=CENTRE)
    assert sample_params(off, np.random.default_rng(0)) == CENTRE


def test_center_key_is_validated_and_round_trips():
    cfg = from_dict(RandomizationConfig, {"center": {"friction": 0.45, "kp_scale": [0.72] * 18}})
    assert cfg.center.kp_scale == (0.72,) * 18
    assert from_dict(RandomizationConfig, to_dict(cfg)) == cfg  # what the run's config.yaml holds
    with pytest.raises(HexpipeError, match="kp_scale"):
        from_dict(RandomizationConfig, {"center": {"kp_scale": [1.0, 1.0]}})
    with pytest.raises(HexpipeError, match="friction"):
        from_dict(RandomizationConfig, {"center": {"friction": -1.0}})


def test_train_params_centres_the_env_of_the_run(tmp_path):
    from hexpipe.learn.trainer import env_config_dict, resolve_train_config
    from hexpipe.sim.env import HexapodCPGEnv
    from hexpipe.stages.train import params_centre_config

    pfile = tmp_path / "calibration.yaml"
    pfile.write_text(yaml.safe_dump({"name": "calibration", "params": CENTRE.to_dict()}))
    file_cfg = params_centre_config({"env": {"randomization": {"kp_scale": [0.9, 1.1]}}}, pfile)
    cfg = resolve_train_config({"terrain": "flat"}, file_cfg)
    rand = cfg.env["randomization"]
    assert rand["center_source"] == str(pfile) and rand["kp_scale"] == [0.9, 1.1]
    env = HexapodCPGEnv(config=env_config_dict(cfg))
    try:
        _, info = env.reset(seed=0)
    finally:
        env.close()
    kp = np.asarray(info["randomization"]["kp_scale"])
    assert np.all((kp >= 0.72 * 0.9 - 1e-12) & (kp <= 0.72 * 1.1 + 1e-12))
    assert info["randomization"]["action_latency_steps"] in (1, 2)


@pytest.mark.slow
def test_train_cli_params_records_the_centre(tmp_path):
    """`hexpipe train --params calibration.yaml`: the run's config.yaml holds the centre
    (and a bad file is one line, exit 2); ~15 s (torch import, 20 steps)."""
    pfile = tmp_path / "calibration.yaml"
    pfile.write_text(yaml.safe_dump({"params": CENTRE.to_dict()}))
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "hexpipe.cli", "train", "--terrain", "flat",
                        "--steps", "20", "--params", str(pfile), "--out", str(out),
                        "--no-progress"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    rand = yaml.safe_load((out / "config.yaml").read_text())["env"]["randomization"]
    assert PhysicalParams.from_dict(rand["center"]) == CENTRE
    assert rand["center_source"] == str(pfile)
    bad = tmp_path / "bad.yaml"
    bad.write_text("params: {kp_scale: [1, 1]}\n")
    r = subprocess.run([sys.executable, "-m", "hexpipe.cli", "train", "--steps", "20",
                        "--params", str(bad), "--out", str(tmp_path / "r2")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "kp_scale" in r.stderr
