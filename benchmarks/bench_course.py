"""Env step cost on a course against single terrains (ratios to rocky, measured in this run).

    PYTHONPATH=. python benchmarks/bench_course.py [--steps 500 --repeats 3]

Rows: rocky (reference), tall-grass (MuJoCo viscosity), tall-grass with the per-body drag field
instead, the default course (low-grass, rocky, tall-grass; the drag field everywhere) with the
robot on its first segment. Open-loop CPG, the env's default sensors; process CPU time per step,
best of the repeats.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np


def _env(terrain: str, field: bool = False):
    from hexpipe.sim.drag import DragField
    from hexpipe.sim.env import HexapodCPGEnv

    env = HexapodCPGEnv(terrain=terrain, episode_s=3600.0)
    if field:
        mu = float(env.model.opt.viscosity)
        env.model.opt.viscosity = 0.0
        env.robot.drag = DragField(np.array([0.0]), np.array([mu]))
    return env


def _time(env, steps: int) -> float:
    env.reset(seed=0)
    zero = np.zeros(2, np.float32)
    start = time.process_time()  # CPU time of this process: less sensitive to a loaded machine
    for _ in range(steps):
        env.step(zero)
    return (time.process_time() - start) / steps


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    envs = {"rocky": _env("rocky"), "tall-grass (viscosity)": _env("tall-grass"),
            "tall-grass (drag field)": _env("tall-grass", field=True),
            "course": _env("course")}
    best = {k: np.inf for k in envs}
    for _ in range(args.repeats):  # interleaved, so load changes hit every row alike
        for name, env in envs.items():
            best[name] = min(best[name], _time(env, args.steps))
    ref = best["rocky"]
    print(json.dumps({name: {"us_per_step": round(t * 1e6, 1), "ratio_to_rocky": round(t / ref, 3)}
                      for name, t in best.items()}, indent=2))


if __name__ == "__main__":
    main()
