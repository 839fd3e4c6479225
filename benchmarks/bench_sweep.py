"""Ray's overhead: a 4-trial sweep through `hexpipe sweep` against the same 4 runs by hand.

The same four `hexpipe train` runs (2 terrains x 2 seeds, --steps each, tiny evals) are made
twice in this run:
  plain  two `hexpipe train` processes at a time, two batches (2 + 2 on the 2 cores)
  ray    `hexpipe sweep` on a private local Ray (start, 4 trials with cpu: 1, reports)
Both are timed end to end from the shell's point of view (process start to exit). Reported: the
two wall times, Ray's overhead = (ray - plain) / ray, and the mean per-trial training time
(summary.json wall_s) in each mode, which shows how much of the difference is the machine's
load moving rather than Ray. Because a shared machine's load moves between the two halves, it
also reports the load-normalized figure: each mode's time outside training = wall - (sum of its
trials' training time) / 2 slots (process start, imports, Ray start, scheduling, idle slots),
and Ray's extra = (ray's - plain's) / ray wall. Goal: overhead <= 5 % of the sweep's wall time.
Run: .venv/bin/python benchmarks/bench_sweep.py [--steps 3000] [--out /tmp/bench_sweep]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import yaml

TERRAINS = ("flat", "low-grass")
SEEDS = (0, 1)


def base_config(steps: int) -> dict:
    return {"steps": steps, "eval_every": max(steps // 4, 1), "checkpoint_every": steps,
            "eval_episodes": 1, "eval_episode_s": 2.0,
            "sac": {"learning_starts": 200, "batch_size": 64}, "env": {"episode_s": 5.0}}


def hexpipe_cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "hexpipe.cli", *args]


def run_plain(root: Path, base: dict) -> tuple[float, list[float]]:
    root.mkdir(parents=True)
    jobs = []
    for terrain in TERRAINS:
        for seed in SEEDS:
            cfg = root / f"{terrain}-s{seed}.yaml"
            cfg.write_text(yaml.safe_dump({**base, "terrain": terrain, "seed": seed}))
            jobs.append((cfg, root / f"{terrain}-s{seed}"))
    start = time.perf_counter()
    for batch in (jobs[:2], jobs[2:]):
        procs = [subprocess.Popen(hexpipe_cmd("train", "--config", str(cfg), "--out", str(out),
                                              "--no-progress"), stdout=subprocess.DEVNULL)
                 for cfg, out in batch]
        for proc in procs:
            if proc.wait() != 0:
                raise SystemExit("a plain run failed")
    wall = time.perf_counter() - start
    trials = [json.loads((out / "summary.json").read_text())["wall_s"] for _, out in jobs]
    return wall, trials


def run_ray(root: Path, base: dict) -> tuple[float, list[float]]:
    root.mkdir(parents=True)
    sweep = root / "sweep.yaml"
    sweep.write_text(yaml.safe_dump({"base": base, "resources_per_trial": {"cpu": 1},
                                     "grid": {"terrain": list(TERRAINS), "seed": list(SEEDS)}}))
    start = time.perf_counter()
    r = subprocess.run(hexpipe_cmd("sweep", "--config", str(sweep), "--out", str(root / "out"),
                                   "--no-progress"), stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - start
    if r.returncode != 0:
        raise SystemExit("the sweep failed")
    trials = [json.loads(p.read_text())["wall_s"]
              for p in sorted((root / "out" / "runs").glob("*/summary.json"))]
    return wall, trials


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--out", type=Path, default=Path("/tmp/bench_sweep"))
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    os.environ.setdefault("MUJOCO_GL", "egl")
    shutil.rmtree(args.out, ignore_errors=True)
    base = base_config(args.steps)
    plain_wall, plain_trials = run_plain(args.out / "plain", base)
    ray_wall, ray_trials = run_ray(args.out / "ray", base)
    overhead = (ray_wall - plain_wall) / ray_wall
    plain_outside = plain_wall - sum(plain_trials) / 2
    ray_outside = ray_wall - sum(ray_trials) / 2
    normalized = (ray_outside - plain_outside) / ray_wall
    result = {"steps": args.steps, "plain_wall_s": plain_wall, "ray_wall_s": ray_wall,
              "overhead_fraction": overhead, "plain_outside_training_s": plain_outside,
              "ray_outside_training_s": ray_outside, "normalized_overhead_fraction": normalized,
              "plain_trial_wall_s": plain_trials, "ray_trial_wall_s": ray_trials,
              "cpus": os.cpu_count(), "load_avg_1m_end": os.getloadavg()[0]}
    mean = lambda xs: sum(xs) / len(xs)  # noqa: E731
    print(f"4 runs x {args.steps} steps (2 terrains x 2 seeds), {os.cpu_count()} CPUs")
    print(f"{'mode':<8}{'wall [s]':>10}{'mean trial train [s]':>22}{'outside training [s]':>22}")
    print(f"{'plain':<8}{plain_wall:>10.1f}{mean(plain_trials):>22.1f}{plain_outside:>22.1f}")
    print(f"{'ray':<8}{ray_wall:>10.1f}{mean(ray_trials):>22.1f}{ray_outside:>22.1f}")
    print(f"Ray overhead: {100 * overhead:.1f} % of the sweep's wall time; load-normalized "
          f"{100 * normalized:.1f} % (goal <= 5 %); load avg at end "
          f"{result['load_avg_1m_end']:.2f}")
    if args.json:
        args.json.write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
