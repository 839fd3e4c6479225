"""Training throughput, and env steps / wall-clock to issue 11's acceptance, SAC vs CrossQ.

Throughput: each setup trains with the paper's Table 1 networks ([256, 256], batch 256, one
gradient step per env step) for --steps env steps after a --warmup of random steps, single env,
torch threads as given: SAC on Pendulum-v1 (the reference), CPG+SAC and joint SAC on rocky, and
CPG+CrossQ on rocky (sb3-contrib, 256-wide critics: hexpipe's CrossQConfig default). Reported:
env steps/s and the ratio to Pendulum.

With --runs, it reads `hexpipe train` run dirs: the wall time and env steps until the in-training
eval first met its (looser) success threshold (state.json), and, for runs with snapshots
(`snapshots/model_<steps>.zip`, copies of the resumable checkpoint taken as it advanced), the
first snapshot that meets the whole acceptance of issue 11 (hexpipe.analysis.acceptance: 10
held-out seeds x 20 s, nominal physics, robot sensing, walking and standing starts, against the
open-loop CPG on the same seeds), with the run's wall-clock at that step (evaluations.csv).
Run: .venv/bin/python benchmarks/bench_train.py [--steps 1500] [--threads 1] [--runs runs/*]
     [--acceptance-episodes 10] [--snapshot-every 10000] [--ship-filter-alpha 0.2]
     [--ship-heading-gain 0.5] [--no-throughput] [--out F.json]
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


def _crossq():
    from sb3_contrib import CrossQ

    return CrossQ


def throughput(algo, env, steps: int, warmup: int) -> float:
    arch = ({"net_arch": {"pi": [256, 256], "qf": [256, 256]}} if algo.__name__ == "CrossQ"
            else {"net_arch": [256, 256]})
    model = algo("MlpPolicy", env, learning_starts=warmup, batch_size=256, policy_kwargs=arch,
                 seed=0, device="cpu", buffer_size=steps + warmup + 10)
    model.learn(warmup)  # random actions, no updates: fills the buffer
    start = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - start)


def _eval(terrain: str, policy: Path | None, config: Path, episodes: int, start: str,
          out: Path) -> dict:
    from hexpipe.stages import eval as stage

    return stage.run(terrain, policy, policy is None, episodes=episodes, seed=0, out=out,
                     progress=False, sensing="robot", start=start, config=config)


def _wall_at(run: Path, steps: int) -> float | None:
    import csv

    path = run / "evaluations.csv"
    if not path.is_file():
        return None
    for row in csv.DictReader(path.open()):
        if int(row["env_steps"]) >= steps:
            return float(row["wall_s"])
    return None


def acceptance_curve(run: Path, episodes: int, scratch: Path,
                     ship_filter_alpha: float | None = None, every: int = 1,
                     ship_heading_gain: float | None = None) -> dict | None:
    """Each snapshot of `run` against issue 11's acceptance; None without snapshots.
    `ship_filter_alpha` / `ship_heading_gain`: the action filter / heading hold set on each
    snapshot as when shipping a model (scripts/set_action_filter.py, set_heading_gain.py), None:
    the run's own. `every`: score only snapshots whose step count is a multiple of it (the last
    one always)."""
    import yaml

    from hexpipe.analysis.acceptance import missed

    snaps = sorted((run / "snapshots").glob("model_*.zip"),
                   key=lambda p: int(p.stem.split("_")[1]))
    if not snaps:
        return None
    snaps = [p for p in snaps if int(p.stem.split("_")[1]) % every == 0 or p == snaps[-1]]
    config = run / "config.yaml"
    cfg = yaml.safe_load(config.read_text())
    terrain = cfg["terrain"]
    if ship_filter_alpha is not None:
        from hexpipe.control.action_mapping import with_filter_alpha

        cfg = with_filter_alpha(cfg, ship_filter_alpha)
    if ship_heading_gain is not None:
        from hexpipe.control.action_mapping import with_heading_gain

        cfg = with_heading_gain(cfg, ship_heading_gain)
    if ship_filter_alpha is not None or ship_heading_gain is not None:
        config = scratch / "config.yaml"
        config.write_text(yaml.safe_dump(cfg))
    open_loop = _eval(terrain, None, config, episodes, "walking", scratch / "open_loop")
    rows, first = [], None
    for snap in snaps:
        steps = int(snap.stem.split("_")[1])
        walk = _eval(terrain, snap, config, episodes, "walking", scratch / "walk")
        stand = _eval(terrain, snap, config, episodes, "standing", scratch / "stand")
        miss = sorted(missed(terrain, walk, stand, open_loop))
        row = {"steps": steps, "wall_s": _wall_at(run, steps), "missed": miss,
               "speed_mps": walk["mean_forward_speed"],
               "stability": [walk[k] for k in ("vertical_accel_std", "roll_angular_accel_std",
                                               "pitch_angular_accel_std")],
               "time_to_target_standing_s": stand["time_to_target_speed_s"]}
        rows.append(row)
        if not miss and first is None:
            first = row
        print(f"  {run.name} {steps:>6} steps: {'all met' if not miss else 'missed ' + ', '.join(miss)}")
    return {"algo": cfg["algo"], "seed": cfg["seed"], "terrain": terrain,
            "ship_filter_alpha": ship_filter_alpha, "ship_heading_gain": ship_heading_gain,
            "open_loop_stability": [open_loop[k] for k in ("vertical_accel_std",
                                                           "roll_angular_accel_std",
                                                           "pitch_angular_accel_std")],
            "snapshots": rows, "first_all_met": first}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=1500)
    parser.add_argument("--warmup", type=int, default=300)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--runs", type=Path, nargs="*", default=[])
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--acceptance-episodes", type=int, default=10)
    parser.add_argument("--no-throughput", action="store_true")
    parser.add_argument("--snapshot-every", type=int, default=1,
                        help="score only snapshots at multiples of this many steps")
    parser.add_argument("--ship-filter-alpha", type=float, default=None,
                        help="action filter set on each snapshot, as when shipping a model")
    parser.add_argument("--ship-heading-gain", type=float, default=None,
                        help="heading hold [1/rad] set on each snapshot, as when shipping a model")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    setups = {
        "sb3_pendulum": lambda: (SAC, gym.make("Pendulum-v1")),
        "cpg_sac_rocky": lambda: (SAC, gym.make("hexpipe/HexapodCPG-v0", terrain="rocky")),
        "joint_sac_rocky": lambda: (SAC, gym.make("hexpipe/HexapodJoints-v0", terrain="rocky")),
        "cpg_crossq_rocky": lambda: (_crossq(), gym.make("hexpipe/HexapodCPG-v0",
                                                         terrain="rocky")),
    }
    result = {"steps": args.steps, "torch_threads": args.threads, "throughput": {}}
    if not args.no_throughput:
        for name, make in setups.items():
            result["throughput"][name] = throughput(*make(), args.steps, args.warmup)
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
            import tempfile

            with tempfile.TemporaryDirectory(prefix="bench-train-") as tmp:
                curve = acceptance_curve(Path(run), args.acceptance_episodes, Path(tmp),
                                         args.ship_filter_alpha, args.snapshot_every,
                                         args.ship_heading_gain)
            if curve is not None:
                row["acceptance"] = curve
                hit = curve["first_all_met"]
                print(f"{run}: whole acceptance first met at "
                      + (f"{hit['steps']} steps, {hit['wall_s']} s" if hit else "no snapshot"))
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
