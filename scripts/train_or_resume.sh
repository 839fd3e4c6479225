#!/usr/bin/env bash
# One training run that survives interruption: skip it when runs/NAME/model.zip exists (done),
# resume it from runs/NAME/checkpoint when that exists (`hexpipe train --resume`, log appended),
# else start it fresh with the given `hexpipe train` arguments (log runs/NAME.log).
# Usage: [BIN=.venv/bin] bash scripts/train_or_resume.sh NAME --terrain rocky --seed 0 ...
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
name=$1; shift
mkdir -p runs
[ -f "runs/$name/model.zip" ] && exit 0
if [ -f "runs/$name/checkpoint/model.zip" ]; then
  exec "$BIN/hexpipe" train --resume "runs/$name" --no-progress >> "runs/$name.log" 2>&1
fi
rm -rf "runs/$name"
exec "$BIN/hexpipe" train "$@" --out "runs/$name" --no-progress > "runs/$name.log" 2>&1
