"""Open-loop CPG sweep of gait rate and gait shape on one terrain: where the speed comes from.

Each variant is the terrain's shipped model config (its sensing, reward and seeds) with CPG
overrides (`env.cpg.rate_cpm`, `env.cpg.mapping.*`), evaluated open loop by `hexpipe eval
--open-loop --config <variant> --terrain T --episodes N --sensing robot` (held-out seeds,
nominal physics). Writes docs/gait_sweep_<terrain>.json and prints a markdown table.

    .venv/bin/python scripts/gait_sweep.py --terrain rocky \
        --variant rate72:rate_cpm=72 --variant hip30:mapping.hip_amp_rad=0.30
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
KEYS = ("mean_forward_speed", "vertical_accel_std", "roll_angular_accel_std",
        "pitch_angular_accel_std", "max_lateral_deviation_m", "mean_episode_reward", "falls")
DEFAULT_VARIANTS = ("default:", "rate66:rate_cpm=66", "rate72:rate_cpm=72", "rate78:rate_cpm=78",
                    "hip30:mapping.hip_amp_rad=0.30", "hip34:mapping.hip_amp_rad=0.34",
                    "knee55:mapping.knee_lift_rad=0.55",
                    "hip30-knee55:mapping.hip_amp_rad=0.30,mapping.knee_lift_rad=0.55",
                    "hip30-knee52:mapping.hip_amp_rad=0.30,mapping.knee_lift_rad=0.52",
                    "hip28-knee52:mapping.hip_amp_rad=0.28,mapping.knee_lift_rad=0.52")


def parse_variant(text: str) -> tuple[str, dict]:
    """'name:key=value,key=value' -> (name, {key: float}); keys under env.cpg."""
    name, _, body = text.partition(":")
    if not name:
        sys.exit(f"variant {text!r} has no name; write NAME:key=value,...")
    sets = {}
    for item in filter(None, body.split(",")):
        key, eq, value = item.partition("=")
        if not eq:
            sys.exit(f"variant {text!r}: {item!r} is not key=value")
        sets[key.strip()] = float(value)
    return name, sets


def variant_config(base: dict, sets: dict) -> dict:
    """`base` with its CPG back at the defaults (rate 60 cycles/min, default joint mapping) and
    then `sets` applied: every variant is measured against the same default gait."""
    cfg = {k: v for k, v in base.items() if k not in ("resolved_env", "hexpipe_version")}
    env = cfg.setdefault("env", {})
    cpg = env["cpg"] = {**(env.get("cpg") or {}), "rate_cpm": 60.0, "mapping": {}}
    for key, value in sets.items():
        node = cpg
        *path, leaf = key.split(".")
        for part in path:
            if not isinstance(node.get(part), dict):
                node[part] = {}
            node = node[part]
        node[leaf] = value
    return cfg


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--terrain", default="rocky")
    ap.add_argument("--model", default=None, help="model dir whose config.yaml to vary "
                    "(default models/<terrain>)")
    ap.add_argument("--variant", action="append", default=None,
                    help="NAME:key=value,... (keys under env.cpg); default: the rate and shape "
                         "sweep of docs/method.md")
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--bin", default=str(ROOT / ".venv" / "bin" / "hexpipe"))
    args = ap.parse_args(argv)
    model = Path(args.model or ROOT / "models" / args.terrain)
    base = yaml.safe_load((model / "config.yaml").read_text())
    out = args.out or ROOT / "docs" / f"gait_sweep_{args.terrain}.json"
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for text in args.variant or DEFAULT_VARIANTS:
            name, sets = parse_variant(text)
            cfg_path = Path(tmp) / f"{name}.yaml"
            cfg_path.write_text(yaml.safe_dump(variant_config(base, sets)))
            run = Path(tmp) / name
            subprocess.run([args.bin, "eval", "--open-loop", "--terrain", args.terrain,
                            "--episodes", str(args.episodes), "--sensing", "robot", "--config",
                            str(cfg_path), "--out", str(run)],
                           check=True, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL)
            m = json.loads((run / "metrics.json").read_text())
            rows.append({"variant": name, "cpg": sets, **{k: m.get(k) for k in KEYS}})
            print(f"{name}: speed {m['mean_forward_speed']:.3f} m/s", file=sys.stderr)
    doc = {"terrain": args.terrain, "episodes": args.episodes, "base_config": str(model),
           "command": "hexpipe eval --open-loop --terrain T --episodes N --sensing robot "
                      "--config <base config with the variant's env.cpg overrides>",
           "rows": rows}
    out.write_text(json.dumps(doc, indent=2) + "\n")
    print("| variant | CPG overrides | speed [m/s] | vert. accel std | roll / pitch ang. accel "
          "std | lateral, first 2 m [m] | reward |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        sets = ", ".join(f"{k} {v:g}" for k, v in r["cpg"].items()) or "-"
        print(f"| {r['variant']} | {sets} | {r['mean_forward_speed']:.3f} | "
              f"{r['vertical_accel_std']:.3f} | {r['roll_angular_accel_std']:.2f} / "
              f"{r['pitch_angular_accel_std']:.2f} | {r['max_lateral_deviation_m']:.3f} | "
              f"{r['mean_episode_reward']:.1f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
