# Session 13 (2026-12-23) experiment, NOT shipped (docs/method.md "Low grass from standstill"):
# the shipped low-grass policy fine-tuned with the shipping action filter (0.1) and heading
# hold (0.5) in the loop and half the episodes standing, with SAC's temperature fixed at 0.002
# (the shipped policy learned 0.042). Why: with the filter, one action moves the CPG by a tenth
# of itself and its effect is spread over ~10 ticks, so the critic's slope in the action is
# small; the entropy term of a tanh-squashed Gaussian then pulls the mean action towards 0,
# the open-loop gait (0.12 m/s on low grass), which is where every earlier fine-tune with the
# filter went (configs/low-grass-finetune-start.yaml: ~0.118 m/s).
# Reproduce: hexpipe train --terrain low-grass --seed 2 --config configs/low-grass-finetune-ent.yaml \
#       --init-from models/low-grass/policy.zip --out runs/s13-lg-ent
steps: 30000
eval_episodes: 5
keep_snapshots: true
checkpoint_every: 5000
sac:
  learning_starts: 500
  ent_coef: "0.002"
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
    heading_gain: 0.5
