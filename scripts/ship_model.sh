#!/usr/bin/env bash
# Ship a trained run as models/<terrain>/: policy.zip (best eval), config.yaml, metrics.json of
# `hexpipe eval` on 10 held-out terrain seeds (20 s episodes, nominal physics, the robot's sensor
# preset), the open-loop baseline's metrics on the same seeds and sensing, the learning curve PNG, and the ONNX export (parity checked).
# Usage: bash scripts/ship_model.sh runs/rocky-sac-cpg-s0 rocky
set -euo pipefail
cd "$(dirname "$0")/.."
RUN=$1; TERRAIN=$2; OUT=models/$TERRAIN; BIN=${BIN:-.venv/bin}
EVAL=(--episodes 10 --sensors robot)
mkdir -p "$OUT"
cp "$RUN/best_model.zip" "$OUT/policy.zip"
cp "$RUN/config.yaml" "$OUT/config.yaml"
cp "$RUN/evaluations.csv" "$OUT/evaluations.csv"
tmp=$(mktemp -d)
$BIN/hexpipe eval --terrain "$TERRAIN" --policy "$OUT" "${EVAL[@]}" --out "$tmp/policy"
$BIN/hexpipe eval --terrain "$TERRAIN" --open-loop "${EVAL[@]}" --out "$tmp/open_loop"
cp "$tmp/policy/metrics.json" "$OUT/metrics.json"
cp "$tmp/policy/speed.png" "$OUT/eval_speed.png"
cp "$tmp/policy/path.png" "$OUT/eval_path.png"
cp "$tmp/open_loop/metrics.json" "$OUT/open_loop_metrics.json"
$BIN/hexpipe plot-training "$RUN" --out "$OUT/learning_curve.png" --force
$BIN/hexpipe export "$OUT" --out "$OUT/policy.onnx" --terrain "$TERRAIN"
rm -rf "$tmp"
