# Parameters of the DVC pipeline (dvc.yaml), at TINY scale: `make pipeline` (= `dvc repro`) runs
# the whole chain in a few minutes on 2 cores, and dvc.lock records exactly these values.
# Training settings are in params_train.yaml (a `hexpipe train --config` file), the sweep in
# params_sweep.yaml (a `hexpipe sweep --config` file). Real scale, e.g.:
#   dvc exp run -S params_train.yaml:steps=40000 -S eval.episodes=5 -S run.duration_s=30
terrain:
  name: rocky        # flat | low-grass | rocky | tall-grass (build-terrain, train, eval)
  seed: 0
  difficulty: 1.0
randomize:
  n: 2               # physical parameter sets; run.params_set plays the "real" robot below
  seed: 0
export:
  n_obs: 1000        # observations per parity source (>= 1000)
eval:
  episodes: 1        # held-out terrain seeds (real scale: 5)
  episode_s: 3.0     # [s] (real scale: 20)
  seed: 0
run:
  duration_s: 4      # [s] of the sim "robot" run that compare and calibrate read (real: 30)
  params_set: set_000
  # ideal: every joint read every tick. The robot's round-robin bus (lx115200) leaves joint
  # readings up to ~180 ms stale and the recordings carry no per-joint read stamps yet, so
  # calibrate cannot fit such a log (docs/calibrate.md); compare works with both.
  bus: ideal
calibrate:
  fit: kp,delay      # parameters to fit (default of the command: all)
  max_windows: 2     # windows per log (command default 8)
  max_nfev: 4        # residual evaluations per fit (command default 20)
