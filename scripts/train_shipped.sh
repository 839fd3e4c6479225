#!/usr/bin/env bash
# Trains the three shipped policies with configs/shipped.yaml, JOBS at a time (default 3: they
# finish together; on 2 cores each runs at ~2/3 speed), resuming a run from its checkpoint
# when one exists. Ship each afterwards with scripts/ship_model.sh.
# Usage: [BIN=.venv/bin] [JOBS=3] bash scripts/train_shipped.sh [terrain ...]
set -euo pipefail
cd "$(dirname "$0")/.."
export BIN=${BIN:-.venv/bin}
terrains=("$@"); [ ${#terrains[@]} -eq 0 ] && terrains=(low-grass rocky tall-grass)
mkdir -p runs
printf '%s\n' "${terrains[@]}" | xargs -P "${JOBS:-3}" -I{} bash -c '
  name="{}-sac-cpg-robot-s0"
  [ -f "runs/$name/model.zip" ] && exit 0
  if [ -f "runs/$name/checkpoint/model.zip" ]; then
    "$BIN/hexpipe" train --resume "runs/$name" --no-progress >> "runs/$name.log" 2>&1
  else
    rm -rf "runs/$name"
    "$BIN/hexpipe" train --terrain {} --seed 0 --config configs/shipped.yaml \
      --out "runs/$name" --no-progress > "runs/$name.log" 2>&1
  fi'
