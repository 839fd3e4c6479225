# SAC vs CrossQ on rocky (issue 11 item 3): configs/shipped.yaml's training recipe (robot
# sensing, reward) at 30 000 env steps (the issue's CrossQ goal), with every checkpoint's policy
# kept (5 000 steps apart) so benchmarks/bench_train.py can score each step count against the
# whole acceptance, with the shipped models' action filter set as when shipping
# (--ship-filter-alpha 0.2). Each run: `hexpipe train --terrain rocky --algo {sac,crossq}
# --seed S --config configs/algo_study.yaml --out runs/rocky-<algo>-study-s<S>`;
# scripts/algo_study.sh runs the four (2 seeds each) and scores them.
steps: 30000
checkpoint_every: 5000  # a checkpoint every eval, each policy kept in snapshots/
keep_snapshots: true
env:
  randomization:
    enabled: true
  standing_start_prob: 0.2
  sensors:
    preset: train
    bus: lx115200
    lin_vel_source: estimated
    attitude_obs: heading_relative
  reward:
    lambda_v: 7.0
    speed_scale_mps: 0.05
    lambda_theta: 3.0
    fall_penalty: 50.0
    speed_window_s: 1.0
    lambda_action_rate: 1.0
