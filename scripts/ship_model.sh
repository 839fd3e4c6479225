#!/usr/bin/env bash
# Ship a trained run as models/<terrain>/: policy.zip (best eval), config.yaml, and
# `hexpipe eval` on 10 held-out terrain seeds (20 s episodes, nominal physics, the robot's
# sensing: LX bus round-robin, estimated velocity, the robot sensor preset):
#   metrics.json                    walking start (CPG on its cycle)
#   standing_metrics.json           standing start (time to v_tar from standstill)
#   open_loop_metrics.json          the open-loop CPG, same seeds, sensing and reward weights,
#   open_loop_standing_metrics.json its standing start; the gait at its nominal rate (the
#                                   paper's baseline: scripts/open_loop_config.py writes
#                                   open_loop.yaml for a model trained at another rate, whose
#                                   own CPG's open loop is open_loop_own_rate_metrics.json)
#   standing60_metrics.json         the standing start on 60 terrain seeds (900000-900059, the
#                                   10 above among them): a 10-seed mean of the time from
#                                   standstill moves by +-0.1 s with the seeds
#   fresh_metrics.json              walking start on 10 more terrain seeds (`--seed 10`:
#   open_loop_fresh_metrics.json    900010-900019), none of which chose the checkpoint (low
#                                   grass and tall grass were chosen on 900000-900002, 3 of
#                                   metrics.json's seeds; the trainer now validates on 800000..)
#   tuned_cpg*.json, tuned_cpg.yaml the open-loop CPG at a rate that walks v_tar behind the
#                                   model's heading hold: nothing learned
#                                   (scripts/ship_tuned_cpg.sh; a model with a hold only)
# plus the learning curve PNG, eval plots and the ONNX export (parity checked).
# Usage: [BIN=.venv/bin] bash scripts/ship_model.sh runs/rocky-sac-cpg-robot-s0 rocky
#        [BIN=.venv/bin] bash scripts/ship_model.sh - rocky    (re-evaluate the shipped policy
#        only: the metric files and eval plots after a metric change; policy, config, learning
#        curve and ONNX stay)
set -euo pipefail
cd "$(dirname "$0")/.."
RUN=$1; TERRAIN=$2; OUT=models/$TERRAIN; BIN=${BIN:-.venv/bin}
EVAL=(--terrain "$TERRAIN" --episodes 10 --sensing robot)
mkdir -p "$OUT"
if [ "$RUN" != "-" ]; then
  cp "$RUN/best_model.zip" "$OUT/policy.zip"
  cp "$RUN/config.yaml" "$OUT/config.yaml"
  cp "$RUN/evaluations.csv" "$OUT/evaluations.csv"
fi
tmp=$(mktemp -d)
$BIN/hexpipe eval --policy "$OUT" "${EVAL[@]}" --out "$tmp/policy"
$BIN/hexpipe eval --policy "$OUT" "${EVAL[@]}" --start standing --out "$tmp/standing"
OLCFG=$(PYTHONPATH=. $BIN/python scripts/open_loop_config.py "$OUT")
$BIN/hexpipe eval --open-loop --config "$OLCFG" "${EVAL[@]}" --out "$tmp/open_loop"
$BIN/hexpipe eval --open-loop --config "$OLCFG" "${EVAL[@]}" --start standing \
  --out "$tmp/open_loop_standing"
rm -f "$OUT/open_loop_own_rate_metrics.json"
if [ "$OLCFG" != "$OUT/config.yaml" ]; then
  $BIN/hexpipe eval --open-loop --config "$OUT/config.yaml" "${EVAL[@]}" --out "$tmp/own_rate"
  cp "$tmp/own_rate/metrics.json" "$OUT/open_loop_own_rate_metrics.json"
fi
$BIN/hexpipe eval --policy "$OUT" --terrain "$TERRAIN" --episodes 60 --sensing robot \
  --start standing --out "$tmp/standing60"
$BIN/hexpipe eval --policy "$OUT" "${EVAL[@]}" --seed 10 --out "$tmp/fresh"
$BIN/hexpipe eval --open-loop --config "$OLCFG" "${EVAL[@]}" --seed 10 \
  --out "$tmp/open_loop_fresh"
cp "$tmp/policy/metrics.json" "$OUT/metrics.json"
cp "$tmp/fresh/metrics.json" "$OUT/fresh_metrics.json"
cp "$tmp/open_loop_fresh/metrics.json" "$OUT/open_loop_fresh_metrics.json"
cp "$tmp/standing/metrics.json" "$OUT/standing_metrics.json"
cp "$tmp/standing60/metrics.json" "$OUT/standing60_metrics.json"
cp "$tmp/policy/speed.png" "$OUT/eval_speed.png"
cp "$tmp/standing/speed.png" "$OUT/eval_speed_standing.png"
cp "$tmp/policy/path.png" "$OUT/eval_path.png"
cp "$tmp/open_loop/metrics.json" "$OUT/open_loop_metrics.json"
cp "$tmp/open_loop_standing/metrics.json" "$OUT/open_loop_standing_metrics.json"
if [ "$($BIN/python -c 'import sys, yaml; e = yaml.safe_load(open(sys.argv[1]))["resolved_env"]
print(1 if (e.get("action_mapping") or {}).get("heading_gain") else 0)' "$OUT/config.yaml")" = 1 ]; then
  BIN=$BIN bash scripts/ship_tuned_cpg.sh "$TERRAIN"
fi
if [ "$RUN" != "-" ]; then
  $BIN/hexpipe plot-training "$RUN" --out "$OUT/learning_curve.png" --force
  $BIN/hexpipe export "$OUT" --out "$OUT/policy.onnx" --terrain "$TERRAIN"
fi
rm -rf "$tmp"
