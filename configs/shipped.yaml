# Training config of the shipped policies (models/<terrain>/): the paper's SAC (Table 1) on the
# CPG env with domain randomization, under the robot's own sensing: joints read round-robin on
# the LX bus (sensors.bus lx115200), the `train` sensor preset (the robot's IMU with wider noise
# and biases), the attitude filter's orientation with its yaw removed (attitude_obs
# heading_free: the filter's yaw is the integral of a biased gyro) and the IMU + leg-odometry
# body velocity (not ground truth), so the policy learns to walk on what the robot will see.
# Reward: docs/method.md "Reward weights of the shipped policies" (r_v on the speed averaged
# over one nominal gait period, a small action-rate term).
steps: 60000
env:
  randomization:
    enabled: true
  standing_start_prob: 0.2
  sensors:
    preset: train
    bus: lx115200
    lin_vel_source: estimated
    attitude_obs: heading_free
  reward:
    lambda_v: 50.0
    lambda_theta: 3.0
    fall_penalty: 50.0
    speed_window_s: 1.0
    lambda_action_rate: 1.0
