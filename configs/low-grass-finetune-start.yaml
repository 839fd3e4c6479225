# Session 8 (2026-12-22) experiment, NOT shipped (docs/method.md "Rocky and low grass: training
# for the standstill start"): the shipped low-grass policy fine-tuned with half the episodes
# standing (standing_start_prob 0.5) and the shipping action filter in the loop (0.1). Every
# snapshot walks at ~0.118 m/s (target 0.1) and settles from standstill in 2 of 5 episodes.
# Reproduce: hexpipe train --terrain low-grass --seed 2 --config configs/low-grass-finetune-start.yaml \
#       --init-from models/low-grass/policy.zip --out runs/s8-lg-start
steps: 30000
eval_episodes: 5
keep_snapshots: true
checkpoint_every: 5000
sac:
  learning_starts: 500
env:
  randomization:
    enabled: true
  standing_start_prob: 0.5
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
