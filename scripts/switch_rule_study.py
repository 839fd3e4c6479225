"""What limits the detection delay after a terrain boundary: the switching rule or the classifier?

Runs a classifier over the held-out course streams of its training data (the `heldout-course`
episodes in `<data>.course.npz`, written by `hexpipe train-classifier --data <data>`: nominal
physics, eval terrain seeds, drivers taking turns) and scores switching rules on its per-tick
probabilities, offline:
- hysteresis N (the runtime's `SwitchLogic`): N consecutive argmax decisions for a new label;
  N = 1 is the raw argmax, the fastest any rule on these outputs can be;
- CUSUM (an evidence accumulator): per label, S = max(0, S + clip(log p_label - log p_active));
  switch when S passes a threshold (strong evidence switches sooner than weak).
Delays are `hexpipe train-classifier`'s (`classify.train.boundary_delays`: from the first tick
on the new segment's terrain to the first tick the active label is it). Writes a JSON table.

    .venv/bin/python scripts/switch_rule_study.py --classifier models/classifier/classifier.onnx \
        --data runs/classifier-rollouts-s5.npz --out docs/switch_rule_study.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from hexpipe import jsonio
from hexpipe.classify.dataset import Episode
from hexpipe.classify.train import active_labels, boundary_delays
from hexpipe.runtime.terrain import FeatureRing, TerrainClassifier

DT_S = 0.02  # the policy tick (50 Hz)


def heldout_course(data: Path) -> list[Episode]:
    path = data.with_suffix(".course.npz")
    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(str(z["meta"]))
        return [Episode(e["terrain"], e["driver"], e["seed"], z[f"f{k}"], z[f"l{k}"], e["fell"])
                for k, e in enumerate(meta["episodes"]) if e["split"] == "heldout-course"]


def probabilities(clf: TerrainClassifier, ep: Episode) -> list[np.ndarray | None]:
    ring = FeatureRing(clf.window, clf.n_features)
    out = []
    for row in ep.features:
        ring.push(row)
        out.append(clf(ring.window()) if ring.full else None)
    return out


def hysteresis_rule(labels, n: int):
    def run(probs, initial):  # the runtime's SwitchLogic on the argmax decisions
        decided = [None if p is None else labels[int(np.argmax(p))] for p in probs]
        return active_labels(decided, labels, n, initial)
    return run


def cusum_rule(labels, threshold: float, clip: float):
    def run(probs, initial):
        current, score, active = labels.index(initial), np.zeros(len(labels)), []
        for p in probs:
            if p is not None:
                lp = np.log(np.clip(p, 1e-6, 1.0))
                score = np.maximum(0.0, score + np.clip(lp - lp[current], -clip, clip))
                score[current] = 0.0
                best = int(np.argmax(score))
                if score[best] > threshold:
                    current, score = best, np.zeros(len(labels))
            active.append(labels[current])
        return active
    return run


def score(rule, episodes, probs, labels) -> dict:
    delays, switches = [], 0
    for ep, ps in zip(episodes, probs):
        act = rule(ps, labels[int(ep.labels[0])])
        switches += sum(1 for a, b in zip(act, act[1:]) if a != b)
        delays += [b["delay_s"] for b in boundary_delays(ep.labels, act, labels, DT_S)]
    boundaries = len(delays)
    found = [d for d in delays if d is not None]
    return {"boundaries": boundaries, "missed": boundaries - len(found),
            "within_1s": int(sum(d <= 1.0 for d in found)),
            "mean_s": float(np.mean(found)) if found else None,
            "max_s": float(np.max(found)) if found else None,
            "switches": switches, "spurious_switches": max(0, switches - boundaries)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--classifier", type=Path, default=Path("models/classifier/classifier.onnx"))
    ap.add_argument("--data", type=Path, default=Path("runs/classifier-rollouts-s5.npz"))
    ap.add_argument("--out", type=Path, default=Path("docs/switch_rule_study.json"))
    args = ap.parse_args()
    clf = TerrainClassifier(args.classifier)
    labels = list(clf.labels)
    episodes = heldout_course(args.data)
    probs = [probabilities(clf, ep) for ep in episodes]
    rows = [{"rule": "hysteresis", "n": n, **score(hysteresis_rule(labels, n), episodes, probs,
                                                    labels)} for n in (1, 3, 5, 8, 12)]
    rows += [{"rule": "cusum", "threshold": th, "clip": clip,
              **score(cusum_rule(labels, th, clip), episodes, probs, labels)}
             for clip in (2.0, 4.0) for th in (4.0, 8.0, 16.0, 32.0)]
    out = {"classifier": str(args.classifier), "data": str(args.data),
           "episodes": len(episodes), "rows": rows}
    args.out.write_text(jsonio.dumps(out, indent=2) + "\n")
    for r in rows:
        print(r)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
