#!/usr/bin/env bash
# SAC vs CrossQ on rocky, 2 seeds each, 30 000 env steps (issue 11 item 3), JOBS at a time
# (default 4: all four share the machine alike, so their wall-clocks compare), then every
# snapshot scored against the whole acceptance (benchmarks/bench_train.py --runs; JSON to
# runs/algo_study[_TAG]_<algo>.json) with SCORE_ARGS (the shipping settings to set on each
# snapshot).
#   first round (default): configs/algo_study.yaml, the knee-0.45 recipe, scored with the
#     shipped action filter of then (--ship-filter-alpha 0.2); runs/rocky-<algo>-study-s<S>
#   second round: CONFIG=configs/algo_study_standstill.yaml TAG=standstill
#     SCORE_ARGS="--ship-heading-gain 0.5" (the shipped rocky recipe from scratch, the filter
#     inside the loop, scored with the shipped heading hold); runs/rocky-<algo>-standstill-s<S>
# Usage: [BIN=.venv/bin] [JOBS=4] [CONFIG=...] [TAG=...] [SCORE_ARGS=...] bash scripts/algo_study.sh
set -euo pipefail
cd "$(dirname "$0")/.."
export BIN=${BIN:-.venv/bin}
export CONFIG=${CONFIG:-configs/algo_study.yaml} TAG=${TAG:-study}
SCORE_ARGS=${SCORE_ARGS:---ship-filter-alpha 0.2}
OUT_TAG=$([ "$TAG" = study ] && echo "" || echo "_$TAG")
mkdir -p runs
printf '%s\n' "sac 0" "sac 1" "crossq 0" "crossq 1" | xargs -P "${JOBS:-4}" -L 1 bash -c '
  bash scripts/train_or_resume.sh "rocky-$0-$TAG-s$1" --terrain rocky --algo "$0" --seed "$1" \
    --config "$CONFIG"'
# one scoring process per algorithm (the two cores), every 10 000 steps
for algo in sac crossq; do
  # shellcheck disable=SC2086  # SCORE_ARGS is a list of options
  MUJOCO_GL=egl "$BIN/python" benchmarks/bench_train.py --no-throughput $SCORE_ARGS \
    --snapshot-every "${EVERY:-10000}" --runs "runs/rocky-$algo-$TAG-s0" "runs/rocky-$algo-$TAG-s1" \
    --out "runs/algo_study${OUT_TAG}_$algo.json" &
done
wait
