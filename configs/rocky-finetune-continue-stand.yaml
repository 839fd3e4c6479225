# Session 17 (2026-12-24) experiment, not shipped (the lead for the next session): session 14's
# SAC rocky handover fine-tune (configs/rocky-finetune-handover-tuned.yaml, seed 6, its 30k
# snapshot: it takes over from the 52-cycle low-grass policy best of every rocky policy screened,
# but walks 0.091 m/s and needs 2.05 s from standstill) continued 10k steps without handover
# starts and with 70 % standing starts. Result at 10k (docs/method.md "Fifth round", session
# 17): every rocky target on the acceptance seeds except the speed (0.091 m/s), from standstill
# 1.50 s, `make demo`'s run 0.091 m/s.
# Reproduce: hexpipe train --terrain rocky --seed 6 --config configs/rocky-finetune-handover-tuned.yaml \
#       --init-from models/rocky/policy.zip --out runs/s14-rocky-ho-tuned-s6   (session 14's parent), then
#   hexpipe train --terrain rocky --seed 6 --config configs/rocky-finetune-continue-stand.yaml \
#       --init-from runs/s14-rocky-ho-tuned-s6/snapshots/model_30000.zip
checkpoint_every: 2500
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
  standing_start_prob: 0.7
eval_episodes: 5
handover:
  max_s: 4.0
  min_s: 1.0
  policies: []
  prob: 0.0
keep_snapshots: true
sac:
  learning_starts: 500
steps: 10000
