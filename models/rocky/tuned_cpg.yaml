terrain: rocky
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
    rate_cpm: 52.5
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
tuned_cpg:
  rate_cpm: 52.5
  speed_mps: 0.09880735067978155
  tried:
  - - 60.0
    - 0.11424290934152108
  - - 52.5
    - 0.09880735067978155
  v_tar_mps: 0.1
  tol_mps: 0.002
  nominal_rate_cpm: 60.0
  seed: 40
  episodes: 10
  terrain_seeds:
  - 900040
  - 900049
  start: walking
  sensing: robot
  heading_hold: true
  by: scripts/tune_cpg_rate.py
