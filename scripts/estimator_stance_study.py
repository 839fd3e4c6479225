"""Body-velocity estimator error with stance from the measured foot height instead of the CPG
phase (docs/method.md "Body-velocity estimator").

The shipped estimator averages leg odometry over the legs the commanded CPG phase calls stance.
The alternative named there: `control.estimator.stance_from_foot_height`, the feet within a
margin of the lowest foot (world z, from forward kinematics of the joint readings brought to the
frame time and the attitude filter's quaternion), alone ("height") or together with the CPG
phase ("both": a leg counts when both call it stance). The study wraps the estimator's `update`
so its stance input is replaced; nothing shipped changes. Rows, seeds, sensing and the error
are scripts/estimator_error.py's (shipped policy of each terrain, held-out seeds, 10 s, error
from t = 1 s on). The policy drives on the estimate, so the true speed moves with the variant.

    PYTHONPATH=. python scripts/estimator_stance_study.py [--episodes 3] [--episode-s 10] \
        [--margins 0.008,0.012,0.02] [--out docs/estimator_stance_study.json]
"""

from __future__ import annotations

import argparse
import importlib.util
import json
from pathlib import Path

import numpy as np

from hexpipe.control.estimator import stance_from_foot_height
from hexpipe.robot.spec import JETHEXA

_spec = importlib.util.spec_from_file_location(
    "estimator_error", Path(__file__).with_name("estimator_error.py"))
estimator_error = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(estimator_error)


def use_foot_height_stance(env, mode: str, margin_m: float) -> None:
    """Replace the stance input of `env`'s estimator: "height" (foot height alone) or "both"
    (foot height and the CPG phase); "cpg" leaves the shipped estimator as it is."""
    if mode == "cpg":
        return
    if mode not in ("height", "both"):
        raise ValueError(f"stance mode {mode!r}: use cpg, height or both")
    estimator = env.pipeline.estimator
    shipped_update = estimator.update

    def update(gyro, accel, quat, q_now, stance, dt_s=None):
        height = stance_from_foot_height(JETHEXA.foot_positions_body(q_now), quat, margin_m)
        if mode == "both":
            height = height & np.asarray(stance, dtype=bool)
        return shipped_update(gyro, accel, quat, q_now, height, dt_s=dt_s)

    estimator.update = update


def variant_row(terrain: str, seeds: list[int], episode_s: float, mode: str,
                margin_m: float) -> dict:
    base, policy = estimator_error.driver(terrain, "policy")
    pooled, _ = estimator_error.pooled_error(
        terrain, base, policy, seeds, episode_s, 0.0,
        prepare=lambda env: use_foot_height_stance(env, mode, margin_m))
    return {"terrain": terrain, "terrain_seeds": seeds, "stance": mode, "margin_m": margin_m,
            **pooled}


def _margins(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise SystemExit(f"--margins {text!r}: give metres separated by commas, "
                         "e.g. 0.012,0.02") from None
    if not values or min(values) <= 0:
        raise SystemExit(f"--margins {text!r}: give positive metres, e.g. 0.012,0.02")
    return values


def main() -> None:
    from hexpipe.sim.randomization import EVAL_TERRAIN_SEED_BASE

    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--episode-s", type=float, default=10.0)
    parser.add_argument("--margins", default="0.008,0.012,0.02")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    margins = _margins(args.margins)
    variants = ([("cpg", 0.0)] + [("height", m) for m in margins]
                + [("both", m) for m in margins])
    held = [EVAL_TERRAIN_SEED_BASE + k for k in range(args.episodes)]
    cases = [(t, held) for t in estimator_error.TERRAINS] + [("rocky", [0])]  # + the demo's
    rows = [variant_row(t, seeds, args.episode_s, mode, m)
            for t, seeds in cases for mode, m in variants]
    print("| terrain (terrain seeds), policy | stance | margin [m] | true speed [m/s] | "
          "bias [m/s] | RMSE [m/s] |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        seeds = r["terrain_seeds"]
        label = f"{seeds[0]}-{seeds[-1]}" if len(seeds) > 1 else f"{seeds[0]}"
        margin = f"{r['margin_m']:.3f}" if r["stance"] != "cpg" else "-"
        print(f"| {r['terrain']} ({label}) | {r['stance']} | {margin} | {r['true_mps']:.3f} | "
              f"{r['bias_mps']:+.3f} | {r['rmse_mps']:.3f} |")
    if args.out:
        args.out.write_text(json.dumps({"episodes": args.episodes, "episode_s": args.episode_s,
                                        "margins_m": margins, "rows": rows}, indent=2) + "\n")


if __name__ == "__main__":
    main()
