# Session 14 (2026-12-24) experiment, not shipped: the shipped rocky policy fine-tuned (its
# own recipe, configs/rocky-finetune-hold.yaml) with half the training episodes starting
# mid-walk under models/low-grass/tuned_cpg.onnx, the tuned CPG at 51 cycles/min behind the
# hold (learn.handover; the lead runs at its own nominal rate, cross-faded as the switcher
# does). Why: in the switched set with the tuned CPG on low grass, the shipped rocky policy
# takes over from it badly (docs/method.md "The tuned CPG in a switched set").
# Reproduce: hexpipe train --terrain rocky --seed 6 --config configs/rocky-finetune-handover-tuned.yaml \
#       --init-from models/rocky/policy.zip --out runs/s14-rocky-ho-tuned-s6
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
handover:
  policies: [models/low-grass/tuned_cpg.onnx]
  prob: 0.5
  min_s: 1.0
  max_s: 4.0
