# Training config of the shipped policies (models/<terrain>/): the paper's SAC (Table 1) on the
# CPG env with domain randomization, under the robot's own sensing: joints read round-robin on
# the LX bus (sensors.bus lx115200), the `train` sensor preset (the robot's IMU with wider noise
# and biases), the attitude filter's quaternion and the IMU + leg-odometry body velocity (not
# ground truth), so the policy learns to walk on what the robot will actually see.
# Reward weights: docs/method.md "Reward weights of the shipped policies".
steps: 45000
env:
  randomization:
    enabled: true
  sensors:
    preset: train
    bus: lx115200
    lin_vel_source: estimated
  reward:
    lambda_v: 30.0
    lambda_theta: 3.0
    fall_penalty: 30.0
