terrain: rocky
algo: sac
controller: cpg
steps: 10000
seed: 6
n_envs: 1
torch_threads: 1
checkpoint_every: 2500
keep_snapshots: true
init_from: runs/s14-rocky-ho-tuned-s6/snapshots/model_30000.zip
init_from_sha256: bd5a6b282e0dc2293a0e054c57aae7baa481222f956cfd2b60e0c61b9f9d3564
eval_every: 5000
eval_episodes: 5
eval_episode_s: 10.0
eval_seed_base: 800000
success_speed_tolerance: 0.2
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
handover:
  policies: []
  policies_sha256: []
  prob: 0.0
  min_s: 1.0
  max_s: 4.0
  blend_ticks: 10
sac:
  learning_rate: 0.0003
  batch_size: 256
  buffer_size: 1000000
  gamma: 0.99
  tau: 0.005
  ent_coef: auto
  net_arch:
  - 256
  - 256
  learning_starts: 500
  train_freq: 1
  gradient_steps: 1
ppo:
  learning_rate: 0.0003
  n_steps: 2048
  batch_size: 64
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  net_arch:
  - 256
  - 256
crossq:
  learning_rate: 0.001
  batch_size: 256
  buffer_size: 1000000
  gamma: 0.99
  ent_coef: auto
  policy_delay: 3
  actor_net_arch:
  - 256
  - 256
  critic_net_arch:
  - 256
  - 256
  learning_starts: 1000
  train_freq: 1
  gradient_steps: 1
resolved_env:
  terrain: rocky
  terrain_seed: 0
  difficulty: 1.0
  episode_s: 20.0
  v_tar_mps: 0.1
  vary_terrain_seed: true
  standing_start_prob: 0.7
  joint_action_scale_rad: 0.5
  control:
    sim_dt_s: 0.002
    cpg_dt_s: 0.005
    policy_dt_s: 0.02
  cpg:
    gait: tripod
    rate_cpm: 60.0
    params: {}
    mapping:
      knee_lift_rad: 0.55
  action_mapping:
    rate_span: 0.5
    turn_span: 0.4
    filter_alpha: 0.1
    heading_gain: 0.5
    start_gate_radius: 0.0
  reward:
    lambda_v: 8.0
    lambda_theta: 6.0
    fall_penalty: 50.0
    speed_window_s: 1.0
    lambda_action_rate: 1.0
    speed_scale_mps: 0.02
    lambda_body_rate: 2.0
  termination:
    max_tilt_rad: 0.8
    torso_contact_is_fall: true
  sensors:
    preset: train
    bus: lx115200
    lin_vel_source: estimated
    attitude_tau_s: 1.0
    attitude_obs: heading_relative
    gyro_bias_samples: 100
  estimator:
    leg_tau_s: 0.08
    leak_tau_s: 1.0
    gravity_mps2: 9.81
    max_leg_speed_mps: 1.5
    slip_tol_mps: 0.0
  randomization:
    enabled: true
    friction:
    - 0.5
    - 1.25
    torso_mass_scale:
    - 0.85
    - 1.2
    torso_com_offset_m: 0.015
    link_mass_scale:
    - 0.9
    - 1.1
    damping_scale:
    - 0.5
    - 2.0
    frictionloss_scale:
    - 0.5
    - 2.0
    kp_scale:
    - 0.8
    - 1.2
    torque_scale:
    - 0.8
    - 1.05
    obs_latency_steps:
    - 0
    - 1
    action_latency_steps:
    - 0
    - 1
    sensor_noise_scale:
    - 0.5
    - 1.5
    gyro_bias_radps: 0.02
    push_interval_s:
    - 4.0
    - 8.0
    push_force_n: 6.0
    push_duration_s: 0.1
    terrain_seed_range:
    - 0
    - 1000000
    center: null
    center_source: null
hexpipe_version: 0.1.0
shipping:
  checkpoint_env_steps: 7500
  checkpoint_chosen_on_terrain_seeds:
  - 900000
  - 900009
  checkpoint_chosen_by: 'hexpipe eval --episodes 10 --sensing robot, walking and standing
    starts, among the 5k / 7.5k / 10k snapshots (the 10k one left one standing episode
    unsettled, the 5k one walked 0.094 m/s); then judged on fresh seeds 900010-900019 and
    900040-900049 and by the switching report on 40 + 120 course seeds (docs/method.md "Fifth
    round", sessions 17-18)'
  heading_gain: 0.5
  heading_gain_why: 'in the training loop (configs/rocky-finetune-continue-lv8.yaml: the hold
    of session 9, gain 0.5 / rad, docs/method.md "Heading hold")'
  lineage:
  - step: 'session 16 shipped rocky policy (git 6688f69:models/rocky/policy.zip)'
    sha256: 00e2c8c143e4e5c53ee64f78282402292c2159ab67a8200468011b814504e4c7
  - step: 'hexpipe train --terrain rocky --seed 6 --config configs/rocky-finetune-handover-tuned.yaml
      --init-from <the above>; its 30k snapshot (session 14, runs/s14-rocky-ho-tuned-s6)'
    sha256: bd5a6b282e0dc2293a0e054c57aae7baa481222f956cfd2b60e0c61b9f9d3564
  - step: 'hexpipe train --terrain rocky --seed 6 --config configs/rocky-finetune-continue-lv8.yaml
      --init-from <the above>; its 7.5k snapshot (session 17, runs/s17-rocky-cont-lv8-s6)'
    sha256: dff17104f576dce8c84b887c6694bc2d832d858a4daf2ea2ce785b275141d0b9
  algo_why: 'SAC, although CrossQ reached the rocky acceptance sooner in benchmarks/bench_train.py
    (one of six seeds, 10k env steps, 5.3 min): the CrossQ set loses the switched course (issue
    14) against the SAC set on 160 course seeds, -5.2 % (docs/method.md "Fifth round", session 17)'
