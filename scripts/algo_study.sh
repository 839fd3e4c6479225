#!/usr/bin/env bash
# SAC vs CrossQ on rocky, 2 seeds each, 30 000 env steps (issue 11 item 3; configs/algo_study.yaml:
# the shipped recipe with a kept policy snapshot every 5 000 steps), JOBS at a time (default 4:
# all four share the machine alike, so their wall-clocks compare), then every snapshot scored
# against the whole acceptance with the shipped action filter (benchmarks/bench_train.py --runs
# --ship-filter-alpha 0.2; JSON to runs/algo_study.json).
# Usage: [BIN=.venv/bin] [JOBS=4] bash scripts/algo_study.sh
set -euo pipefail
cd "$(dirname "$0")/.."
export BIN=${BIN:-.venv/bin}
mkdir -p runs
printf '%s\n' "sac 0" "sac 1" "crossq 0" "crossq 1" | xargs -P "${JOBS:-4}" -L 1 bash -c '
  bash scripts/train_or_resume.sh "rocky-$0-study-s$1" --terrain rocky --algo "$0" --seed "$1" \
    --config configs/algo_study.yaml'
# one scoring process per algorithm (the two cores), every 10 000 steps
for algo in sac crossq; do
  MUJOCO_GL=egl "$BIN/python" benchmarks/bench_train.py --no-throughput --ship-filter-alpha 0.2 \
    --snapshot-every "${EVERY:-10000}" --runs "runs/rocky-$algo-study-s0" "runs/rocky-$algo-study-s1" \
    --out "runs/algo_study_$algo.json" &
done
wait
