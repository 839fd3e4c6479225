# The shipped rocky policy's training (session 7, 2026-12-20; docs/method.md "Rocky: a higher
# knee lift"): seed 1's best checkpoint (5 000 steps), shipped with action filter 0.1. The
# recipe of configs/rocky-finetune-stride.yaml with the default hip stroke and
# env.cpg.mapping.knee_lift_rad 0.55 (the open loop on rocky: 0.103 m/s, lateral 0.358 m
# against the default's 0.081 / 0.597: fewer stubbed feet; docs/gait_sweep_rocky.json), its
# best checkpoint chosen on the trainer's validation seeds (800000 + k, 5 episodes), not on
# the acceptance's.
# Reproduce (the parent is the rocky policy shipped before, sha256 3c07114e...):
#   git show 7e9c444:models/rocky/policy.zip > /tmp/rocky-parent.zip
#   hexpipe train --terrain rocky --seed 1 --config configs/rocky-finetune-knee.yaml \
#       --init-from /tmp/rocky-parent.zip --out runs/rocky-knee55-ft-s1
#   PYTHONPATH=. python scripts/set_action_filter.py <model folder> 0.1
steps: 30000
eval_episodes: 5
keep_snapshots: true
checkpoint_every: 5000
sac:
  learning_starts: 500
env:
  randomization:
    enabled: true
  standing_start_prob: 0.2
  sensors:
    preset: train
    bus: lx115200
    lin_vel_source: estimated
    attitude_obs: heading_relative
  cpg:
    mapping:
      knee_lift_rad: 0.55
  reward:
    lambda_v: 7.0
    speed_scale_mps: 0.05
    lambda_theta: 3.0
    fall_penalty: 50.0
    speed_window_s: 1.0
    lambda_action_rate: 1.0
    lambda_body_rate: 2.0
