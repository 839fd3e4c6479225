"""Training throughput: CPG+SAC and joint SAC against SB3 SAC on Pendulum-v1, same run.

Each setup trains SAC with the paper's Table 1 networks ([256, 256], batch 256, one gradient step
per env step) for --steps env steps after a --warmup of random steps, single env, torch threads
as given. Reported: env steps/s and the ratio to Pendulum (the cost of our env on top of SAC's
own update). With --runs, it also reads finished `hexpipe train` run dirs and reports the wall
time and env steps until the eval first met the success threshold (state.json).
Run: .venv/bin/python benchmarks/bench_train.py [--steps 1500] [--threads 1] [--runs runs/*]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import gymnasium as gym
import torch
from stable_baselines3 import SAC

import hexpipe.sim  # noqa: F401  (registers the env ids)


def throughput(env, steps: int, warmup: int) -> float:
    model = SAC("MlpPolicy", env, learning_starts=warmup, batch_size=256,
                policy_kwargs={"net_arch": [256, 256]}, seed=0, device="cpu",
                buffer_size=steps + warmup + 10)
    model.learn(warmup)  # random actions, no updates: fills the buffer
    start = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=1500)
    parser.add_argument("--warmup", type=int, default=300)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--runs", type=Path, nargs="*", default=[])
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    setups = {
        "sb3_pendulum": lambda: gym.make("Pendulum-v1"),
        "cpg_sac_rocky": lambda: gym.make("hexpipe/HexapodCPG-v0", terrain="rocky"),
        "joint_sac_rocky": lambda: gym.make("hexpipe/HexapodJoints-v0", terrain="rocky"),
    }
    result = {"steps": args.steps, "torch_threads": args.threads, "throughput": {}}
    for name, make in setups.items():
        result["throughput"][name] = throughput(make(), args.steps, args.warmup)
    ref = result["throughput"]["sb3_pendulum"]
    print(f"{'setup':<18}{'env steps/s':>12}{'vs Pendulum':>13}")
    for name, sps in result["throughput"].items():
        print(f"{name:<18}{sps:>12.1f}{sps / ref:>13.2f}")
    result["runs"] = []
    for run in args.runs:
        state = Path(run) / "checkpoint" / "state.json"
        if state.is_file():
            s = json.loads(state.read_text())
            row = {"run": str(run), "first_success_step": s.get("first_success_step"),
                   "first_success_wall_s": s.get("first_success_wall_s"),
                   "total_wall_s": s.get("wall_s"), "num_timesteps": s.get("num_timesteps")}
            result["runs"].append(row)
            print(f"{run}: success at {row['first_success_step']} steps, "
                  f"{row['first_success_wall_s']} s (run total {row['total_wall_s']:.0f} s)")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
