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
printf '%s\n' "${terrains[@]}" | xargs -P "${JOBS:-3}" -I{} \
  bash scripts/train_or_resume.sh "{}-sac-cpg-robot-s0" --terrain {} --seed 0 \
    --config configs/shipped.yaml
