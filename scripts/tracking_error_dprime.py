"""How well does the joint tracking error separate low from tall grass, next to the
accelerometer? d' (difference of the means over the pooled std) of per-window statistics on the
training splits of a `hexpipe train-classifier --data` rollout cache.

    PYTHONPATH=. python scripts/tracking_error_dprime.py runs/classifier-rollouts.npz [--window 50]

Tracking error = the CPG's joint reference in force at each row (the cache's `q{k}` arrays,
`Episode.extra["targets"]`) minus the bus-read joint angle of the observation (feature rows
10..27), per joint; per window its mean, std and mean |.|. Next to them: the std of the
accelerometer (rows 50..52) and of the joint velocities (rows 28..45). Each episode's first
window is skipped (the start transient). Prints the 20 statistics with the largest |d'|.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from hexpipe.runtime.terrain import ACCEL_SLICE


def window_stats(feats: np.ndarray, refs: np.ndarray, window: int) -> np.ndarray:
    err = refs - feats[:, 10:28]
    rows = []
    for i in range(1, len(feats) // window):
        s = slice(i * window, (i + 1) * window)
        e = err[s]
        rows.append(np.concatenate([e.mean(0), e.std(0), np.abs(e).mean(0),
                                    feats[s, ACCEL_SLICE].std(0), feats[s, 28:46].std(0)]))
    return np.array(rows).reshape(-1, 18 * 4 + 3)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cache", help="the terrains part of a train-classifier --data cache")
    ap.add_argument("--window", type=int, default=50)
    args = ap.parse_args()
    with np.load(args.cache, allow_pickle=False) as z:
        meta = json.loads(str(z["meta"]))
        if f"q{0}" not in z.files:
            raise SystemExit(f"{args.cache} holds no joint references; collect it again with "
                             "this hexpipe (DATA_VERSION terrains >= 3)")
        by: dict[str, list] = {}
        for k, e in enumerate(meta["episodes"]):
            if e["split"].startswith("train"):
                by.setdefault(e["terrain"], []).append(
                    window_stats(z[f"f{k}"], z[f"q{k}"], args.window))
    names = ([f"err_mean.j{j}" for j in range(18)] + [f"err_std.j{j}" for j in range(18)]
             + [f"err_abs.j{j}" for j in range(18)] + ["accel_std.x", "accel_std.y",
                                                        "accel_std.z"]
             + [f"qvel_std.j{j}" for j in range(18)])
    low, tall = (np.concatenate(by[t]) for t in ("low-grass", "tall-grass"))
    d = (low.mean(0) - tall.mean(0)) / np.sqrt(0.5 * (low.var(0) + tall.var(0)) + 1e-12)
    print(f"{len(low)} low-grass and {len(tall)} tall-grass windows of {args.window} rows")
    for i in np.argsort(-np.abs(d))[:20]:
        print(f"{names[i]:14s} d' {d[i]:+.2f}   low {low[:, i].mean():+.4f}   "
              f"tall {tall[:, i].mean():+.4f}")


if __name__ == "__main__":
    main()
