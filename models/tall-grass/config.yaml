terrain: tall-grass
algo: sac
controller: cpg
steps: 80000
seed: 0
n_envs: 1
torch_threads: 1
checkpoint_every: 10000
eval_every: 5000
eval_episodes: 3
eval_episode_s: 10.0
eval_seed_base: 900000
success_speed_tolerance: 0.2
env:
  randomization:
    enabled: true
  standing_start_prob: 0.2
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
  learning_starts: 1000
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
  terrain: tall-grass
  terrain_seed: 0
  difficulty: 1.0
  episode_s: 20.0
  v_tar_mps: 0.1
  vary_terrain_seed: true
  standing_start_prob: 0.2
  joint_action_scale_rad: 0.5
  control:
    sim_dt_s: 0.002
    cpg_dt_s: 0.005
    policy_dt_s: 0.02
  cpg:
    gait: tripod
    rate_cpm: 60.0
    params: {}
    mapping: {}
  action_mapping:
    rate_span: 0.5
    turn_span: 0.4
    filter_alpha: 0.1
    heading_gain: 0.5
  reward:
    lambda_v: 7.0
    lambda_theta: 3.0
    fall_penalty: 50.0
    speed_window_s: 1.0
    lambda_action_rate: 1.0
    speed_scale_mps: 0.05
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
  trained_filter_alpha: 1.0
  filter_alpha: 0.1
  why: 'set after training: docs/method.md "Action filter"'
  heading_gain: 0.5
  heading_gain_why: 'set after training (session 9), chosen on terrain seeds 900020-900049:
    docs/method.md "Heading hold"'
  algo_why: 'SAC: issue 11''s SAC-against-CrossQ comparison ran on rocky (benchmarks/bench_train.py, docs/benchmarks.md) and on low grass (session 12); on neither did a CrossQ policy ship (rocky: its set loses the switched course, -5.2 % over 160 seeds; low grass: no snapshot met the acceptance). Tall grass was not trained with CrossQ'
