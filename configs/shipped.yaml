# Training config of the shipped policies (models/<terrain>/): the paper's SAC (Table 1) on the
# CPG env with domain randomization, under the robot's own sensing: joints read round-robin on
# the LX bus (sensors.bus lx115200), the `train` sensor preset (the robot's IMU with wider noise
# and biases), the attitude filter's orientation on a gyro whose bias was averaged from
# stationary readings before the walk, yaw relative to the walk's start heading (attitude_obs
# heading_relative, docs/method.md "Heading-relative attitude") and the IMU + leg-odometry
# body velocity (not ground truth), so the policy learns to walk on what the robot will see.
# Action filter: the shipped policies train without it and ship with action_mapping
# filter_alpha 0.1 (a first-order low-pass on the action, time constant 0.19 s), set after
# training by `scripts/set_action_filter.py models/<terrain> 0.1` (recorded under `shipping:` in
# each model's config.yaml): with it every stability metric is below the open-loop CPG's. One
# alpha for all three: a switched set shares the loop's filter. (0.2 until 2026-12-20; the
# same recipe trained with the filter in the loop, alpha 0.1, 60 000 steps, turned worse;
# docs/method.md "Action filter".)
# Reward: docs/method.md "Reward weights of the shipped policies" (r_v on the speed averaged
# over one nominal gait period with a sharper peak at v_tar, a small action-rate term).
# The shipped low-grass run (and the rocky policy's parent) trained 50 000 steps, then resumed
# to 80 000 (`hexpipe train --resume` on a copy with steps 80000); a straight run of this file
# trains 80 000. The shipped rocky policy since 2026-12-20 is that parent (git show
# 7e9c444:models/rocky/policy.zip) fine-tuned by configs/rocky-finetune-knee.yaml.
steps: 80000
# The low-grass and tall-grass best checkpoints were chosen on terrain seeds 900000-900002, 3 of the 10
# acceptance seeds (the trainer's default before 2026-12-20; it now validates on 800000 +
# k, sim/randomization.py VALIDATION_TERRAIN_SEED_BASE): pinned so this file still reproduces
# them. A new model trained from a copy should drop this line.
eval_seed_base: 900000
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
