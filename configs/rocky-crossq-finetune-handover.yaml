# Session 17 (2026-12-24) experiment: session 11's CrossQ rocky policy (the fifth round's seed 1,
# 10k snapshot: every rocky target and `make demo` met alone) fine-tuned with its own recipe
# (configs/algo_study_hold.yaml) and a third of the training episodes starting mid-walk under
# the shipped low-grass policy (the 52-cycle gait since session 16), handed over as the
# switcher does (learn.handover). Why: on the 40-seed switching report its rocky segment earns
# 2976 when it walked the low grass itself but 2118 when it takes over from the low-grass
# policy at the boundary (oracle), so the set loses issue 14's gain (docs/method.md "Fifth
# round", session 17). A third rather than session 12's half: that run lost the standstill
# start with only a quarter of its episodes starting standing in the agent's hands.
# Result: worse, it falls and slows; not shipped (docs/method.md "Fifth round", session 17).
# Reproduce: hexpipe train --terrain rocky --algo crossq --seed S --config
#   configs/rocky-crossq-finetune-handover.yaml --init-from <the fifth round's seed-1 10k model>
steps: 10000
checkpoint_every: 2500
keep_snapshots: true
eval_episodes: 5
handover:
  policies: [models/low-grass]
  prob: 0.33
  min_s: 1.0
  max_s: 4.0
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
