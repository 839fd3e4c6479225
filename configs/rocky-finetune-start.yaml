# Session 8 (2026-12-22) experiment, NOT shipped (docs/method.md "Rocky and low grass: training
# for the standstill start"): the shipped rocky policy fine-tuned for the time from standstill:
# half the episodes start standing (standing_start_prob 0.5, was 0.2), a sharper speed peak
# (reward.speed_scale_mps 0.02, was 0.05: |v - v_tar| = 0.02 m/s halves r_v) and the shipping
# action filter in the training loop (action_mapping.filter_alpha 0.1; the shipped policy trained
# with 1.0). Its 30 000-step snapshot settles from standstill in ~1.4 s in 8 of 10 validation
# episodes but walks slower and less straight than the shipped policy.
# Reproduce (the parent is the rocky policy shipped since session 7, sha256 fa75a6ed...):
#   hexpipe train --terrain rocky --seed 2 --config configs/rocky-finetune-start.yaml \
#       --init-from models/rocky/policy.zip --out runs/s8-rocky-start
checkpoint_every: 5000
env:
  cpg:
    mapping:
      knee_lift_rad: 0.55
  randomization:
    enabled: true
  reward:
    fall_penalty: 50.0
    lambda_action_rate: 1.0
    lambda_body_rate: 2.0
    lambda_theta: 3.0
    lambda_v: 7.0
    speed_scale_mps: 0.02
    speed_window_s: 1.0
  sensors:
    attitude_obs: heading_relative
    bus: lx115200
    lin_vel_source: estimated
    preset: train
  standing_start_prob: 0.5
  action_mapping:
    filter_alpha: 0.1
eval_episodes: 5
keep_snapshots: true
sac:
  learning_starts: 500
steps: 30000
