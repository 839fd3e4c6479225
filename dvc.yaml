# hexpipe as a DVC pipeline:
#   build_terrain -> train -> export -> eval
#   randomize ---------------------> run (sim "robot", MCAP) -> compare, calibrate
#   sweep (many trainings on local Ray)
# `make pipeline` (= `dvc repro` with the venv's bin on PATH) runs it on the TINY parameters in
# params.yaml, params_train.yaml and params_sweep.yaml (a few minutes on 2 cores); dvc.lock records
# what produced the outputs, so `dvc status` says what changed since. Real scale is a parameter
# change away: `dvc exp run -S params_train.yaml:steps=40000`. Every stage is a plain hexpipe
# command, so everything also works without DVC. Outputs live under runs/dvc/ (git-ignored), and
# each output carries the config that produced it (terrain.yaml, index.json, the run's
# config.yaml, policy.onnx.json, metrics.json, the MCAP's metadata, calibration.json, sweep.yaml).
# Code dependencies are whole packages (.dvcignore leaves __pycache__ out of their hashes).
# Metrics are cached like every other output (runs/ is not in git), so `dvc push` / `dvc pull`
# carry them too.
stages:
  build_terrain:
    cmd: hexpipe build-terrain ${terrain.name} --seed ${terrain.seed} --difficulty ${terrain.difficulty} --out runs/dvc/terrain
    deps:
      - hexpipe/stages/build_terrain.py
      - hexpipe/terrain
      - hexpipe/robot
    params:
      - terrain
    outs:
      - runs/dvc/terrain
  randomize:
    cmd: hexpipe randomize --n ${randomize.n} --seed ${randomize.seed} --out runs/dvc/randomization
    deps:
      - hexpipe/stages/randomize.py
      - hexpipe/sim/randomization.py
      - hexpipe/sim/params.py
    params:
      - randomize
    outs:
      - runs/dvc/randomization
  train:
    cmd: hexpipe train --config params_train.yaml --terrain ${terrain.name} --out runs/dvc/train --no-progress
    deps:
      - hexpipe/stages/train.py
      - hexpipe/learn
      - hexpipe/sim
      - hexpipe/cpg
      - hexpipe/control
      - runs/dvc/terrain
    params:
      - terrain.name
      - params_train.yaml:
    outs:
      - runs/dvc/train
  export:
    cmd: hexpipe export runs/dvc/train --out runs/dvc/policy.onnx --terrain ${terrain.name} --n-obs ${export.n_obs}
    deps:
      - hexpipe/stages/export.py
      - hexpipe/export
      - runs/dvc/train
    params:
      - terrain.name
      - export
    outs:
      - runs/dvc/policy.onnx
      - runs/dvc/policy.onnx.json
  eval:
    cmd: hexpipe eval --terrain ${terrain.name} --policy runs/dvc/policy.onnx --episodes ${eval.episodes} --episode-s ${eval.episode_s} --seed ${eval.seed} --out runs/dvc/eval
    deps:
      - hexpipe/stages/eval.py
      - hexpipe/analysis
      - runs/dvc/policy.onnx
    params:
      - terrain.name
      - eval
    metrics:
      - runs/dvc/eval/metrics.json
    plots:
      - runs/dvc/eval/speed.png
      - runs/dvc/eval/stability.png
      - runs/dvc/eval/path.png
  run:
    cmd: hexpipe run --backend sim --policy runs/dvc/policy.onnx --terrain runs/dvc/terrain/scene.xml --params runs/dvc/randomization/${run.params_set}.yaml --duration ${run.duration_s} --bus ${run.bus} --record runs/dvc/run.mcap --fast
    deps:
      - hexpipe/stages/run.py
      - hexpipe/runtime
      - runs/dvc/policy.onnx
      - runs/dvc/terrain
      - runs/dvc/randomization
    params:
      - run
    outs:
      - runs/dvc/run.mcap
      - runs/dvc/run.summary.json
  compare:
    cmd: hexpipe compare runs/dvc/run.mcap --terrain runs/dvc/terrain/scene.xml --out runs/dvc/compare
    deps:
      - hexpipe/stages/compare.py
      - hexpipe/analysis
      - runs/dvc/run.mcap
    outs:
      - runs/dvc/compare/report.html
      - runs/dvc/compare/config.json
    metrics:
      - runs/dvc/compare/metrics.json
  # Fit the sim's physical parameters to the recorded log (hexpipe calibrate; docs/calibrate.md).
  # The result, runs/dvc/calibrate/calibration.yaml, loads with --params in run / compare / eval.
  # --force: the folder holds DVC's other outputs of this stage (DVC removes them before a run).
  calibrate:
    cmd: hexpipe calibrate runs/dvc/run.mcap --terrain runs/dvc/terrain/scene.xml --fit ${calibrate.fit} --max-windows ${calibrate.max_windows} --max-nfev ${calibrate.max_nfev} --out runs/dvc/calibrate --force
    deps:
      - hexpipe/stages/calibrate.py
      - hexpipe/analysis
      - runs/dvc/run.mcap
    params:
      - calibrate
    outs:
      - runs/dvc/calibrate/calibration.yaml
      - runs/dvc/calibrate/report.html
    metrics:
      - runs/dvc/calibrate/calibration.json
  # Many trainings at once (hexpipe sweep on Ray Tune; docs/scale.md), here 2 seeds x 300 steps.
  # The real sweeps are configs/sweep_*.yaml (`hexpipe sweep --config ...`, or point this stage
  # at one); `dvc repro compare` skips this stage.
  sweep:
    cmd: hexpipe sweep --config params_sweep.yaml --out runs/dvc/sweep --no-progress
    deps:
      - hexpipe/stages/sweep.py
      - hexpipe/sweep
      - hexpipe/learn
      - hexpipe/sim
    params:
      - params_sweep.yaml:
    outs:
      - runs/dvc/sweep
plots:
  - runs/dvc/sweep/curves.png
  - runs/dvc/train/evaluations.csv:
      x: env_steps
      y: eval_reward
