# hexpipe as a DVC pipeline: build-terrain -> randomize -> train -> export -> eval -> run -> compare -> calibrate.
# `dvc repro` runs it; `dvc exp run -S terrain.name=tall-grass` varies it. Every stage is a plain
# hexpipe command, so everything also works without DVC. Outputs live under runs/dvc/ (git-ignored).
stages:
  build_terrain:
    cmd: hexpipe build-terrain ${terrain.name} --seed ${terrain.seed} --difficulty ${terrain.difficulty} --out runs/dvc/terrain
    deps:
      - hexpipe/terrain
      - hexpipe/robot
    params:
      - terrain
    outs:
      - runs/dvc/terrain
  randomize:
    cmd: hexpipe randomize --n ${randomize.n} --seed ${randomize.seed} --out runs/dvc/randomization
    deps:
      - hexpipe/sim/randomization.py
    params:
      - randomize
    outs:
      - runs/dvc/randomization
  train:
    cmd: hexpipe train --terrain ${terrain.name} --steps ${train.steps} --seed ${train.seed} --algo ${train.algo} --controller ${train.controller} --out runs/dvc/train --no-progress
    deps:
      - hexpipe/sim
      - hexpipe/cpg
      - hexpipe/control
      - hexpipe/learn
      - runs/dvc/terrain
    params:
      - terrain
      - train
    outs:
      - runs/dvc/train
  export:
    cmd: hexpipe export runs/dvc/train --out runs/dvc/policy.onnx --terrain ${terrain.name}
    deps:
      - runs/dvc/train
      - hexpipe/export
    outs:
      - runs/dvc/policy.onnx
      - runs/dvc/policy.onnx.json
  eval:
    cmd: hexpipe eval --terrain ${terrain.name} --policy runs/dvc/policy.onnx --episodes ${eval.episodes} --seed ${eval.seed} --out runs/dvc/eval
    deps:
      - runs/dvc/policy.onnx
    params:
      - eval
    metrics:
      - runs/dvc/eval/metrics.json:
          cache: false
    plots:
      - runs/dvc/eval/speed.png
      - runs/dvc/eval/stability.png
      - runs/dvc/eval/path.png
  run:
    cmd: hexpipe run --backend sim --policy runs/dvc/policy.onnx --terrain runs/dvc/terrain/scene.xml --params runs/dvc/randomization/${run.params_set}.yaml --duration ${run.duration_s} --record runs/dvc/run.mcap --fast
    deps:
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
      - runs/dvc/run.mcap
      - hexpipe/analysis
    outs:
      - runs/dvc/compare/report.html
    metrics:
      - runs/dvc/compare/metrics.json:
          cache: false
  # Fit the sim's physical parameters to the recorded log (hexpipe calibrate; docs/calibrate.md).
  # The result, runs/dvc/calibrate/calibration.yaml, loads with --params in run / compare.
  calibrate:
    cmd: hexpipe calibrate runs/dvc/run.mcap --terrain runs/dvc/terrain/scene.xml --out runs/dvc/calibrate --force
    deps:
      - runs/dvc/run.mcap
      - hexpipe/analysis
    outs:
      - runs/dvc/calibrate/calibration.yaml
      - runs/dvc/calibrate/report.html
    metrics:
      - runs/dvc/calibrate/calibration.json:
          cache: false
  # Many trainings at once (hexpipe sweep on Ray Tune; docs/scale.md): the shipped setup on every
  # terrain x 3 seeds. Heavy (9 x 40k steps); `dvc repro compare` skips it.
  sweep:
    cmd: hexpipe sweep --config configs/sweep_seeds.yaml --out runs/dvc/sweep --no-progress
    deps:
      - configs/sweep_seeds.yaml
      - hexpipe/sweep
      - hexpipe/learn
      - hexpipe/sim
    outs:
      - runs/dvc/sweep
plots:
  - runs/dvc/sweep/curves.png
  - runs/dvc/train/evaluations.csv:
      x: env_steps
      y: eval_reward
