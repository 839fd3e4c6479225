terrain: low-grass
resolved_env:
  terrain: low-grass
  terrain_seed: 0
  difficulty: 1.0
  episode_s: 20.0
  v_tar_mps: 0.1
  vary_terrain_seed: true
  standing_start_prob: 0.5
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
    start_gate_radius: 0.0
  reward:
    lambda_v: 7.0
    lambda_theta: 3.0
    fall_penalty: 50.0
    speed_window_s: 1.0
    lambda_action_rate: 1.0
    speed_scale_mps: 0.05
    lambda_body_rate: 0.0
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
open_loop:
  nominal_rate_cpm: 60.0
  model_rate_cpm: 52.0
  by: scripts/open_loop_config.py
