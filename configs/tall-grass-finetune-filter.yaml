# Session 11 (2026-12-23) experiment: the shipped tall-grass policy (configs/shipped.yaml, trained
# without the action filter; it ships with filter 0.1 and the heading hold 0.5, set after
# training, and loses 4 % reward to the filter, docs/method.md "Action filter") fine-tuned with
# both inside the training loop, the rest of its recipe unchanged. As for rocky (session 8),
# the policy learns with the controller it ships with.
# Reproduce: hexpipe train --terrain tall-grass --seed 1 --config configs/tall-grass-finetune-filter.yaml \
#       --init-from models/tall-grass/policy.zip --out runs/s11-tg-filter-s1
steps: 30000
eval_episodes: 5
keep_snapshots: true
checkpoint_every: 5000
sac:
  learning_starts: 500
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
  action_mapping:
    filter_alpha: 0.1
    heading_gain: 0.5
