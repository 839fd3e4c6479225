# The shipped rocky policy's training (session 8, 2026-12-22; docs/method.md "Rocky: trained for
# the standstill start"): the rocky policy shipped in session 7 (sha256 fa75a6ed..., itself
# configs/rocky-finetune-knee.yaml) fine-tuned for the time from standstill:
# - half the episodes start standing (standing_start_prob 0.5, was 0.2);
# - a sharper speed peak (reward.speed_scale_mps 0.02, was 0.05);
# - twice the attitude weight (reward.lambda_theta 6, was 3): without it the sharper peak
#   costs the heading (configs/rocky-finetune-start.yaml, not shipped);
# - the shipping action filter inside the training loop (action_mapping.filter_alpha 0.1).
# Shipped: seed 6's 15 000-step snapshot, chosen on terrain seeds 900040-900049.
# Reproduce (the parent: `git show 8b965a6:models/rocky/policy.zip > /tmp/rocky-parent.zip`):
#   hexpipe train --terrain rocky --seed 6 --config configs/rocky-finetune-standstill.yaml \
#       --init-from /tmp/rocky-parent.zip --out runs/s8-rocky-th6
#   (the policy: runs/s8-rocky-th6/snapshots/model_15000.zip)
checkpoint_every: 5000
env:
  action_mapping:
    filter_alpha: 0.1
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
