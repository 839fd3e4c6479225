#!/usr/bin/env bash
# The baseline "tuned CPG + heading hold, nothing learned" beside a shipped model
# (docs/method.md "A tuned CPG with the heading hold"): the open-loop CPG's rate searched on
# screening seeds 900040-900049 (scripts/tune_cpg_rate.py -> models/<terrain>/tuned_cpg.yaml),
# then evaluated behind the model's heading hold on the same seeds and sensing as
# scripts/ship_model.sh's rows:
#   tuned_cpg_metrics.json           walking start, 900000-900009
#   tuned_cpg_standing_metrics.json  standing start (time to v_tar from standstill)
#   tuned_cpg_standing60_metrics.json the standing start on 60 terrain seeds, 900000-900059
#   tuned_cpg.onnx                   the same controller as a policy file for the robot
#                                    (`hexpipe export --open-loop`; `hexpipe deploy --policy`)
# Called by scripts/ship_model.sh; alone: [BIN=.venv/bin] bash scripts/ship_tuned_cpg.sh rocky
set -euo pipefail
cd "$(dirname "$0")/.."
TERRAIN=$1; OUT=models/$TERRAIN; BIN=${BIN:-.venv/bin}
EVAL=(--terrain "$TERRAIN" --episodes 10 --sensing robot)
PYTHONPATH=. $BIN/python scripts/tune_cpg_rate.py "$OUT"
tmp=$(mktemp -d)
$BIN/hexpipe eval --open-loop --hold --config "$OUT/tuned_cpg.yaml" "${EVAL[@]}" --out "$tmp/walk"
$BIN/hexpipe eval --open-loop --hold --config "$OUT/tuned_cpg.yaml" "${EVAL[@]}" \
  --start standing --out "$tmp/standing"
$BIN/hexpipe eval --open-loop --hold --config "$OUT/tuned_cpg.yaml" --terrain "$TERRAIN" \
  --episodes 60 --sensing robot --start standing --out "$tmp/standing60"
cp "$tmp/walk/metrics.json" "$OUT/tuned_cpg_metrics.json"
cp "$tmp/standing60/metrics.json" "$OUT/tuned_cpg_standing60_metrics.json"
cp "$tmp/standing/metrics.json" "$OUT/tuned_cpg_standing_metrics.json"
$BIN/hexpipe export --open-loop --config "$OUT/tuned_cpg.yaml" --out "$OUT/tuned_cpg.onnx"
rm -rf "$tmp"
