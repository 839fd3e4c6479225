# SHIPPED as models/low-grass since session 16 (seed 2, its 10k snapshot; docs/method.md "Low
# grass on the 52-cycle gait"). The parent (--init-from) is the low-grass policy shipped before
# it: models/low-grass/policy.zip up to commit 7decf99, sha256 7af860381f96... (the model's
# config.yaml pins it).
# Session 14 (2026-12-24) experiment: the shipped low-grass policy fine-tuned on the CPG at 52
# cycles/min (the rate the shipped policy's mean a0 of -0.27 walks, and the rate at which the
# open-loop CPG walks v_tar on low grass; docs/method.md "A tuned CPG with the heading hold"),
# with the shipping filter (0.1) and heading hold (0.5) in the loop, half the starts standing
# and SAC's learned temperature. Why: every fine-tune with the filter drifts the mean action
# to 0 (docs/method.md "What drives the low-grass fine-tunes ..."); at 52 cycles/min the
# action 0 is the gait that walks v_tar, so the drift costs nothing.
# Reproduce: git show 7decf99:models/low-grass/policy.zip > parent.zip
#   hexpipe train --terrain low-grass --seed 2 --config configs/low-grass-finetune-52.yaml \
#       --init-from parent.zip --out runs/s14-lg-52   (then its snapshots/model_10000.zip)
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
  cpg:
    rate_cpm: 52.0
  action_mapping:
    filter_alpha: 0.1
    heading_gain: 0.5
