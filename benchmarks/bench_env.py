"""Env steps/s against raw physics of the same scene and substeps, in one run, per terrain.

The env's cost ratio = (time per env step) / (time of its `n_substeps` physics steps done in C
by `mujoco.rollout` with the very controls the env applied, from the same state). The env runs
with its defaults: the simulated servo bus (`sensors.bus: lx115200`), sensor preset `train`.
Goal: <= 1.15.
Run: .venv/bin/python benchmarks/bench_env.py [--steps 3000] [--out runs/bench/env.json]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np

import hexpipe.sim  # noqa: F401  (registers the env ids)

TERRAINS = ("flat", "low-grass", "rocky", "tall-grass")


def bench(terrain: str, steps: int, repeats: int) -> dict:
    """Env steps vs the same physics in C: `mujoco.rollout` of the exact per-substep controls
    the env applied, from the same initial state (single thread, so the raw side walks the
    same gait with the same contacts)."""
    from mujoco import rollout

    env = gym.make("hexpipe/HexapodCPG-v0", terrain=terrain, randomization=False,
                   episode_s=3600.0, max_episode_steps=-1)
    u = env.unwrapped
    action = np.zeros(2)
    nsub = u.n_substeps
    env_times, raw_times = [], []
    for _ in range(repeats):
        env.reset(seed=0)
        m, d = u.model, u.data
        state_spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        initial = np.empty(mujoco.mj_stateSize(m, state_spec))
        mujoco.mj_getState(m, d, initial, state_spec)
        start = time.process_time()
        for _ in range(steps):
            env.step(action)
        env_times.append((time.process_time() - start) / steps)
        # Replay the controls the env applied: reset again, record them step by step.
        env.reset(seed=0)
        controls = np.empty((steps * nsub, m.nu))
        for k in range(steps):
            old = u._targets.copy()
            env.step(action)
            new = u._targets
            for j in range(nsub):
                controls[k * nsub + j] = old + (new - old) * ((j + 1) / nsub)
        data = mujoco.MjData(m)
        start = time.process_time()
        rollout.rollout(m, data, initial[None], controls[None])
        raw_times.append((time.process_time() - start) / steps)
    env.close()
    t_env, t_raw = min(env_times), min(raw_times)
    return {"terrain": terrain, "env_steps_per_s": 1 / t_env,
            "raw_equiv_steps_per_s": 1 / t_raw, "raw_mj_step_per_s": nsub / t_raw,
            "ratio_env_over_raw": t_env / t_raw, "n_substeps": nsub}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    rows = [bench(t, args.steps, args.repeats) for t in TERRAINS]
    print(f"{'terrain':<12}{'env steps/s':>13}{'raw-equiv/s':>13}{'mj_step/s':>12}{'ratio':>8}")
    for r in rows:
        print(f"{r['terrain']:<12}{r['env_steps_per_s']:>13.0f}{r['raw_equiv_steps_per_s']:>13.0f}"
              f"{r['raw_mj_step_per_s']:>12.0f}{r['ratio_env_over_raw']:>8.2f}")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
