#!/usr/bin/env bash
# Trains the three shipped policies with configs/shipped.yaml, two at a time (2 cores), then
# ships each (scripts/ship_model.sh). Usage: bash scripts/train_shipped.sh
set -euo pipefail
cd "$(dirname "$0")/.."
printf '%s\n' low-grass rocky tall-grass | xargs -P 2 -I{} bash -c '
  name="{}-sac-cpg-robot-s0"
  [ -f "runs/$name/model.zip" ] && exit 0
  if [ -f "runs/$name/checkpoint/model.zip" ]; then
    .venv/bin/hexpipe train --resume "runs/$name" --no-progress >> "runs/$name.log" 2>&1
  else
    rm -rf "runs/$name"
    .venv/bin/hexpipe train --terrain {} --seed 0 --config configs/shipped.yaml \
      --out "runs/$name" --no-progress > "runs/$name.log" 2>&1
  fi'
