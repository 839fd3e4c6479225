# Fine-tuning config of the shipped rocky policy (models/rocky/, 2026-12-20): the recipe of
# configs/shipped.yaml (SAC, robot sensing, domain randomization, its reward) with
# - a longer hip stroke, env.cpg.mapping.hip_amp_rad 0.30 instead of 0.25: on rocky ground the
#   open-loop CPG reaches v_tar at about the default gait's roll / pitch (docs/gait_sweep_rocky.json),
#   where a faster step rate costs steadiness (docs/method.md "Rocky: a longer stride");
# - a roll / pitch body-rate term, reward.lambda_body_rate 2 (w_x^2 + w_y^2; about the size of
#   the orientation term on rocky ground), for "steadier than the open-loop CPG";
# - 30 000 steps from the previously shipped rocky policy (`--init-from`, its sha256 pinned in
#   models/rocky/config.yaml: `git show 4ee8344:models/rocky/policy.zip`), a short random
#   warm-up (learning_starts 500), snapshots every 5 000 steps; shipped: the 30 000 snapshot.
# Reproduce: git show 4ee8344:models/rocky/policy.zip > parent.zip
#   hexpipe train --terrain rocky --seed 2 --config configs/shipped-rocky-finetune.yaml \
#     --init-from parent.zip --out runs/rocky-h30-ft-br2-s2
#   then ship runs/rocky-h30-ft-br2-s2/snapshots/model_30000.zip with filter 0.2.
steps: 30000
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
