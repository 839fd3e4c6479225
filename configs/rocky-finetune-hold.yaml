# Session 11 (2026-12-23) experiment: the shipped rocky recipe (configs/rocky-finetune-standstill.yaml)
# with the shipped heading hold (gain 0.5 / rad) inside the training loop
# (learn.wrappers.HeadingHoldInLoop), so the policy learns with the controller it ships with
# instead of having the hold bolted on after training (docs/method.md "Heading hold").
# Reproduce (the parent: `git show 8b965a6:models/rocky/policy.zip > /tmp/rocky-parent.zip`):
#   hexpipe train --terrain rocky --seed 6 --config configs/rocky-finetune-hold.yaml \
#       --init-from /tmp/rocky-parent.zip --out runs/s11-rocky-hold-s6
checkpoint_every: 5000
env:
  action_mapping:
    filter_alpha: 0.1
    heading_gain: 0.5
  cpg:
    mapping:
      knee_lift_rad: 0.55
  randomization:
    enabled: true
  reward:
    fall_penalty: 50.0
    lambda_action_rate: 1.0
    lambda_body_rate: 2.0
    lambda_theta: 6.0
    lambda_v: 7.0
    speed_scale_mps: 0.02
    speed_window_s: 1.0
  sensors:
    attitude_obs: heading_relative
    bus: lx115200
    lin_vel_source: estimated
    preset: train
  standing_start_prob: 0.5
eval_episodes: 5
keep_snapshots: true
sac:
  learning_starts: 500
steps: 30000
