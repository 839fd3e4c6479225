"""The action low-pass on already-trained policies: each model evaluated with its own config but
`action_mapping.filter_alpha` overridden (no retraining), beside the open-loop CPG on the same
seeds. Shows how much of a policy's roll / pitch unsteadiness is its period-to-period action
jitter (docs/method.md "Action filter").

`hexpipe eval` protocol: 10 held-out terrain seeds x 20 s, nominal physics, robot sensing,
walking start. The policies of 2026-12-15 (trained unfiltered) are at commit a288d21:
  git worktree add /tmp/hexpipe-a288d21 a288d21
  PYTHONPATH=. python scripts/action_filter_study.py --models /tmp/hexpipe-a288d21/models \
      --alphas 1,0.2,0.1 --out docs/action_filter_study.json
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import yaml

from hexpipe.analysis.acceptance import STABILITY
from hexpipe.control.action_mapping import with_filter_alpha
from hexpipe.stages import eval as stage

TERRAINS = ("low-grass", "rocky", "tall-grass")
KEYS = ("mean_forward_speed", "max_lateral_deviation_m", *STABILITY)


def evaluate(terrain: str, model: Path | None, config: dict, alpha: float | None,
             episodes: int, tmp: Path) -> dict:
    config = {**config, "resolved_env": dict(config.get("resolved_env") or config.get("env") or {})}
    if alpha is not None:
        config = with_filter_alpha(config, alpha)
    path = tmp / f"config-{terrain}-{alpha}.yaml"
    path.write_text(yaml.safe_dump(config))
    m = stage.run(terrain, model, model is None, episodes=episodes, seed=0,
                  out=tmp / f"eval-{terrain}-{alpha}", progress=False, sensing="robot",
                  config=path)
    return {k: m[k] for k in KEYS} | {"falls": m["falls"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--models", type=Path, default=Path("models"))
    parser.add_argument("--alphas", default="1,0.2,0.1")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--terrain", action="append", default=None)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    alphas = [float(a) for a in args.alphas.split(",")]
    rows = []
    with tempfile.TemporaryDirectory(prefix="action-filter-") as tmp:
        for terrain in args.terrain or TERRAINS:
            folder = args.models / terrain
            config = yaml.safe_load((folder / "config.yaml").read_text())
            rows.append({"terrain": terrain, "controller": "open-loop", "filter_alpha": None,
                         **evaluate(terrain, None, config, None, args.episodes, Path(tmp))})
            for alpha in alphas:
                rows.append({"terrain": terrain, "controller": "policy", "filter_alpha": alpha,
                             **evaluate(terrain, folder, config, alpha, args.episodes,
                                        Path(tmp))})
    print("| terrain | controller | filter_alpha | speed [m/s] | lateral 2 m [m] | vert. accel "
          "std | roll / pitch ang. accel std | falls |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['terrain']} | {r['controller']} | {r['filter_alpha'] or '-'} | "
              f"{r['mean_forward_speed']:.3f} | {r['max_lateral_deviation_m']:.3f} | "
              f"{r['vertical_accel_std']:.3f} | {r['roll_angular_accel_std']:.2f} / "
              f"{r['pitch_angular_accel_std']:.2f} | {r['falls']} |")
    if args.out:
        args.out.write_text(json.dumps({"models": str(args.models), "episodes": args.episodes,
                                        "rows": rows}, indent=2) + "\n")


if __name__ == "__main__":
    main()
