"""What a shipped model's reward is made of, beside its open loop's: the mean per-episode sum of
each reward term (`info["reward_terms"]`: velocity, orientation, fall, action rate, body rate)
on the acceptance seeds, the way `hexpipe eval` scores them (models/README.md).

The episodes are `hexpipe eval --policy models/<t> --terrain <t> --episodes N --sensing robot`
and `hexpipe eval --open-loop --config models/<t>/open_loop.yaml (or config.yaml) ...`: the same
policy loading, env config, seeds and episode loop (`analysis.rollout.run_episode`'s). As a
check, each episode's summed terms are compared with the per-episode reward the model's own
metrics.json / open_loop_metrics.json committed: the largest difference is printed, and above
1e-6 of an episode's reward the script stops with one line (the files are not this protocol's).

    PYTHONPATH=. python scripts/reward_terms.py --terrain tall-grass [--episodes 10] [--out F]
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

import gymnasium as gym
import numpy as np

MODELS = Path("models")


class SumTerms(gym.Wrapper):
    """Sums each step's reward terms (`info["reward_terms"]`) and reward over an episode."""

    def __init__(self, inner):
        super().__init__(inner)
        self.sums: dict[str, float] = defaultdict(float)

    def step(self, action):
        obs, reward, term, trunc, info = self.env.step(action)
        for name, value in info["reward_terms"].items():
            self.sums[name] += float(value)
        self.sums["total"] += float(reward)
        return obs, reward, term, trunc, info


def episode_terms(env, loaded, seed: int, terrain_seed: int) -> dict[str, float]:
    """One episode of `analysis.rollout.run_episode` (eval's, walking start); the sum of each
    reward term and of the reward."""
    from hexpipe.analysis.rollout import run_episode

    summed = SumTerms(env)
    run_episode(summed, loaded, seed=seed, terrain_seed=terrain_seed, start="walking")
    return dict(summed.sums)


def driver_terms(terrain: str, driver: str, episodes: int) -> dict:
    import hexpipe.sim  # noqa: F401  (registers the envs)
    from hexpipe.analysis.rollout import load_policy
    from hexpipe.config import load_yaml
    from hexpipe.sim.randomization import EVAL_TERRAIN_SEED_BASE
    from hexpipe.stages.eval import SENSING
    from hexpipe.stages.eval_env import eval_env_config

    folder = MODELS / terrain
    if driver == "policy":
        loaded, committed = load_policy(folder), folder / "metrics.json"
        env_source = loaded.env_config
    else:  # the open-loop column's config (models/README.md)
        loaded, committed = load_policy(None), folder / "open_loop_metrics.json"
        config = folder / "open_loop.yaml"
        config = config if config.is_file() else folder / "config.yaml"
        cfg = load_yaml(config)
        env_source = cfg.get("resolved_env") or cfg.get("env") or {}
    ref = json.loads(committed.read_text())
    episode_s = float(ref["config"]["episode_s"])
    env_cfg = eval_env_config(env_source, terrain, episode_s, {**SENSING["robot"],
                                                              "preset": "robot"})
    env = gym.make("hexpipe/HexapodCPG-v0", config=env_cfg,
                   max_episode_steps=int(round(episode_s / env_cfg.control.policy_dt_s)))
    per = [episode_terms(env, loaded, k, EVAL_TERRAIN_SEED_BASE + k) for k in range(episodes)]
    env.close()
    committed_rewards = [e["mean_episode_reward"] for e in ref["per_episode"][:episodes]]
    diff = max(abs(p["total"] - c) for p, c in zip(per, committed_rewards))
    if diff > 1e-6 * max(abs(c) for c in committed_rewards):
        raise SystemExit(f"{terrain} {driver}: the summed terms differ from {committed} by up to "
                         f"{diff:.3g}; its episodes were not scored this way (regenerate it with "
                         "scripts/ship_model.sh)")
    return {"terrain": terrain, "driver": driver, "episodes": episodes,
            "mean_terms": {n: float(np.mean([p[n] for p in per])) for n in per[0]},
            "max_abs_diff_to_committed": diff, "committed": str(committed)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--terrain", required=True, choices=("low-grass", "rocky", "tall-grass"))
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    if not 1 <= args.episodes <= 10:
        raise SystemExit(f"--episodes {args.episodes}: give 1 .. 10 (the committed metrics' "
                         "episodes, which the check compares with)")
    rows = [driver_terms(args.terrain, d, args.episodes) for d in ("policy", "open-loop")]
    names = list(rows[0]["mean_terms"])
    print(f"| {args.terrain}, {args.episodes} acceptance seeds | " + " | ".join(names) + " |")
    print("|---|" + "---|" * len(names))
    for r in rows:
        print(f"| {r['driver']} | " + " | ".join(f"{r['mean_terms'][n]:.1f}" for n in names)
              + " |")
    pol, ol = (r["mean_terms"] for r in rows)
    print("| policy - open loop | " + " | ".join(f"{pol[n] - ol[n]:+.1f}" for n in names) + " |")
    print("largest |summed terms - committed episode reward|: "
          + ", ".join(f"{r['driver']} {r['max_abs_diff_to_committed']:.2g}" for r in rows))
    if args.out:
        args.out.write_text(json.dumps(rows, indent=2) + "\n")


if __name__ == "__main__":
    main()
