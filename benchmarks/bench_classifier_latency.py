"""Terrain classifier latency per call with onnxruntime, as a ratio to a shipped policy's call
in the same run (no torch / SB3 needed: the light companion of bench_policy_latency.py).

    .venv/bin/python benchmarks/bench_classifier_latency.py [--steps 3000] [--rounds 3]
        [--policy models/rocky/policy.onnx] [--classifier models/classifier/classifier.onnx]
        [--baseline-classifier OTHER.onnx]

Runners (one intra-op thread each, alternating rounds so machine load hits all alike):
  policy         OnnxPolicy.__call__ on the shipped policy (io-binding): the loop's policy call
  classifier     TerrainClassifier.__call__ on a full (1, window, n_features) window
  baseline       (with --baseline-classifier) another classifier the same way, e.g. the
                 previous shipped one (`git show REV:models/classifier/classifier.onnx`)
  switcher_tick  PolicySwitcher.__call__ (feature row + ring + classifier + hysteresis + the
                 policy): the whole per-tick cost of switching
Goal (issue 14): classifier <= 100 us a call on this CPU.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
from pathlib import Path

import numpy as np
from bench_policy_latency import _time_calls  # the same per-call timer (no torch at import)

ROOT = Path(__file__).resolve().parents[1]
GOAL_US = 100.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--policy", type=Path, default=ROOT / "models" / "rocky" / "policy.onnx")
    ap.add_argument("--classifier", type=Path,
                    default=ROOT / "models" / "classifier" / "classifier.onnx")
    ap.add_argument("--baseline-classifier", type=Path, default=None)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    import onnxruntime as ort

    from hexpipe.runtime.policy import OnnxPolicy
    from hexpipe.runtime.terrain import PolicySwitcher, TerrainClassifier

    policy = OnnxPolicy(args.policy)
    clf = TerrainClassifier(args.classifier)
    rng = np.random.default_rng(0)
    obs = rng.normal(0, 0.3, size=(args.steps, 46)).astype(np.float32)
    wins = rng.normal(size=(args.steps, 1, clf.window, clf.n_features)).astype(np.float32)
    switcher = PolicySwitcher({lab: policy for lab in clf.labels}, clf, lambda: 0.3,
                              accel=lambda: np.array([0.1, -0.2, 9.8]))
    for x in obs[:clf.window]:
        switcher(x)  # the ring is full: every timed tick classifies
    runners = {"policy": (policy, obs), "classifier": (clf, wins), "switcher_tick": (switcher, obs)}
    if args.baseline_classifier is not None:
        base = TerrainClassifier(args.baseline_classifier)
        runners["baseline"] = (base, rng.normal(size=(args.steps, 1, base.window,
                                                      base.n_features)).astype(np.float32))
    for fn, xs in runners.values():
        for x in xs[:200]:
            fn(x)
    samples: dict[str, list[np.ndarray]] = {k: [] for k in runners}
    for _ in range(args.rounds):
        for name, (fn, xs) in runners.items():
            samples[name].append(_time_calls(fn, xs))
    res = {}
    for name, chunks in samples.items():
        us = np.concatenate(chunks) / 1e3
        res[name] = {"p50_us": float(np.percentile(us, 50)), "p99_us": float(np.percentile(us, 99)),
                     "mean_us": float(us.mean()), "n": int(len(us))}
    c, p = res["classifier"], res["policy"]
    summary = {"benchmark": "terrain classifier latency, batch 1, onnxruntime, 1 thread",
               "results": res, "classifier_over_policy_p50": c["p50_us"] / p["p50_us"],
               "classifier_over_policy_p99": c["p99_us"] / p["p99_us"],
               "goal_us": GOAL_US, "goal_met_p50": c["p50_us"] <= GOAL_US,
               "goal_met_p99": c["p99_us"] <= GOAL_US,
               **({"classifier_over_baseline_p50": c["p50_us"] / res["baseline"]["p50_us"],
                   "baseline": str(args.baseline_classifier)} if "baseline" in res else {}),
               "classifier": {"path": str(args.classifier), "window": clf.window,
                              "n_features": clf.n_features},
               "policy": str(args.policy),
               "machine": {"cpu_count": os.cpu_count(), "loadavg_1min": os.getloadavg()[0],
                           "python": platform.python_version(), "onnxruntime": ort.__version__},
               "config": {"steps": args.steps, "rounds": args.rounds, "threads": 1}}
    text = json.dumps(summary, indent=2)
    print(text)
    if args.out:
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
