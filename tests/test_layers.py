"""The layers hold: import-linter's contracts (pyproject.toml) and light top-level imports."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def test_import_contracts_hold():
    exe = shutil.which("lint-imports") or str(Path(sys.executable).with_name("lint-imports"))
    if not Path(exe).exists():
        pytest.fail("lint-imports is missing: pip install -e '.[dev]' (import-linter)")
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    out = subprocess.run([exe, "--no-cache"], cwd=REPO, env=env, capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-2000:]
    assert "0 broken" in out.stdout


@pytest.mark.parametrize("module", ["hexpipe", "hexpipe.control", "hexpipe.control.pipeline",
                                    "hexpipe.cpg", "hexpipe.runtime.loop"])
def test_light_imports_pull_no_heavy_packages(module):
    code = (f"import sys, {module}\n"
            "heavy = [m for m in ('gymnasium', 'torch', 'mujoco', 'stable_baselines3') "
            "if m in sys.modules]\n"
            "print(','.join(heavy))")
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True,
                         text=True, timeout=60, env={**os.environ, "PYTHONPATH": str(REPO)})
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "", f"import {module} pulled in {out.stdout.strip()}"


def test_registered_specs_carry_max_episode_steps():
    import gymnasium as gym

    import hexpipe.sim  # noqa: F401

    for env_id in ("hexpipe/HexapodCPG-v0", "hexpipe/HexapodJoints-v0"):
        assert gym.spec(env_id).max_episode_steps == hexpipe.sim.MAX_EPISODE_STEPS
