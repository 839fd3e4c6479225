# Training config of the shipped policies (models/<terrain>/): the paper's SAC (Table 1) on the
# CPG env with domain randomization, under the robot's own sensing: joints read round-robin on
# the LX bus (sensors.bus lx115200), the `train` sensor preset (the robot's IMU with wider noise
# and biases), the attitude filter's orientation on a gyro whose bias was averaged from
# stationary readings before the walk, yaw relative to the walk's start heading (attitude_obs
# heading_relative, docs/method.md "Heading-relative attitude") and the IMU + leg-odometry
# body velocity (not ground truth), so the policy learns to walk on what the robot will see.
# Action filter: a first-order low-pass on the policy's action per period (action_mapping
# filter_alpha 0.1, time constant ~0.19 s, a fifth of a gait cycle; docs/method.md "Action
# filter"): the policies of 2026-12-15 changed their CPG command by ~0.24 every 20 ms, and that
# jitter made them less steady than the open loop.
# Reward: docs/method.md "Reward weights of the shipped policies" (r_v on the speed averaged
# over one nominal gait period with a sharper peak at v_tar, a small action-rate term).
steps: 60000
env:
  randomization:
    enabled: true
  standing_start_prob: 0.2
  action_mapping:
    filter_alpha: 0.1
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
