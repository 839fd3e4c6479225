# Rocky fine-tuning with a higher knee lift (session 7, 2026-12-20; an experiment, see
# docs/method.md): the recipe of configs/rocky-finetune-stride.yaml with the default hip stroke
# and env.cpg.mapping.knee_lift_rad 0.55 (the open loop on rocky: 0.103 m/s, lateral 0.358 m
# against the default's 0.081 / 0.597: fewer stubbed feet; docs/gait_sweep_rocky.json), its
# best checkpoint chosen on the trainer's validation seeds (800000 + k, 5 episodes), not on
# the acceptance's.
# Reproduce: hexpipe train --terrain rocky --seed S --config configs/rocky-finetune-knee.yaml \
#     --init-from models/rocky --out runs/rocky-knee55-ft-sS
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
