# The rocky fine-tuning experiment of 2026-12-20 (docs/method.md "Rocky: a longer stride,
# fine-tuned"; NOT shipped: its speed gain on the 10 acceptance seeds did not hold on 20 fresh
# ones). The recipe of configs/shipped.yaml (SAC, robot sensing, domain randomization, its
# reward) with
# - a longer hip stroke, env.cpg.mapping.hip_amp_rad 0.30 instead of 0.25: on rocky ground the
#   open-loop CPG reaches v_tar at about the default gait's roll / pitch (docs/gait_sweep_rocky.json);
# - a roll / pitch body-rate term, reward.lambda_body_rate 2 (w_x^2 + w_y^2; about the size of
#   the orientation term on rocky ground);
# - 30 000 steps from the shipped rocky policy (`--init-from`), a short random warm-up
#   (learning_starts 500), snapshots every 5 000 steps.
# Reproduce: hexpipe train --terrain rocky --seed 2 --config configs/rocky-finetune-stride.yaml \
#     --init-from models/rocky --out runs/rocky-h30-ft-br2-s2
steps: 30000
eval_seed_base: 900000  # the trainer's default when this ran (now 800000, the validation seeds)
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
      hip_amp_rad: 0.30
  reward:
    lambda_v: 7.0
    speed_scale_mps: 0.05
    lambda_theta: 3.0
    fall_penalty: 50.0
    speed_window_s: 1.0
    lambda_action_rate: 1.0
    lambda_body_rate: 2.0
