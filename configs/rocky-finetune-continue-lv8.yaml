# Session 17 (2026-12-24) candidate, NOT shipped yet (switching not judged): the continuation of
# configs/rocky-finetune-continue-stand.yaml with the speed weight lambda_v 8 (was 7), from the
# same parent (session 14's runs/s14-rocky-ho-tuned-s6, its 30k snapshot), seed 6, 10k steps.
# Its 7.5k snapshot meets every rocky target of issue 11 on the acceptance seeds (0.0989 m/s, from
# standstill 1.84 s), the walking targets on the fresh seeds 900010-900019 (0.1012 m/s), and
# `make demo`'s run (0.0998 m/s). docs/method.md "Fifth round", session 17, says what is left:
# a classifier retrained on its set and the switching report on 40 + 120 seeds.
# Reproduce: the parent as in configs/rocky-finetune-continue-stand.yaml, then
#   hexpipe train --terrain rocky --seed 6 --config configs/rocky-finetune-continue-lv8.yaml \
#       --init-from runs/s14-rocky-ho-tuned-s6/snapshots/model_30000.zip --out runs/s17-rocky-cont-lv8-s6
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
    lambda_v: 8.0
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
