classifier:
  terrains:
  - low-grass
  - rocky
  - tall-grass
  episodes: 24
  heldout_episodes: 8
  nominal_episodes: 12
  course_episodes: 10
  course_train_episodes: 40
  course: course
  course_episode_s: 0.0
  seed: 0
  episode_s: 20.0
  window: 100
  stride: 5
  splice_ratio: 0.5
  splice_min_new_frac: 0.2
  epochs: 40
  batch_size: 256
  lr: 0.002
  width: 48
  stem_stride: 4
  demean: true
  dropout: 0.3
  torch_threads: 1
  hysteresis: 8
  sensors: robot
  # trained on a set whose ONNX files are, network for network, the ones in models/ (the rocky
  # one differs in its config metadata only: the shipping record was added after export)
  policies_dir: models
metadata:
  labels:
  - low-grass
  - rocky
  - tall-grass
  window: 100
  n_features: 53
  features:
  - obs.quat_wxyz.w
  - obs.quat_wxyz.x
  - obs.quat_wxyz.y
  - obs.quat_wxyz.z
  - obs.lin_vel_body.x
  - obs.lin_vel_body.y
  - obs.lin_vel_body.z
  - obs.ang_vel_body.x
  - obs.ang_vel_body.y
  - obs.ang_vel_body.z
  - obs.joint_pos.LF_hip
  - obs.joint_pos.LF_knee
  - obs.joint_pos.LF_ankle
  - obs.joint_pos.RF_hip
  - obs.joint_pos.RF_knee
  - obs.joint_pos.RF_ankle
  - obs.joint_pos.LM_hip
  - obs.joint_pos.LM_knee
  - obs.joint_pos.LM_ankle
  - obs.joint_pos.RM_hip
  - obs.joint_pos.RM_knee
  - obs.joint_pos.RM_ankle
  - obs.joint_pos.LR_hip
  - obs.joint_pos.LR_knee
  - obs.joint_pos.LR_ankle
  - obs.joint_pos.RR_hip
  - obs.joint_pos.RR_knee
  - obs.joint_pos.RR_ankle
  - obs.joint_vel.LF_hip
  - obs.joint_vel.LF_knee
  - obs.joint_vel.LF_ankle
  - obs.joint_vel.RF_hip
  - obs.joint_vel.RF_knee
  - obs.joint_vel.RF_ankle
  - obs.joint_vel.LM_hip
  - obs.joint_vel.LM_knee
  - obs.joint_vel.LM_ankle
  - obs.joint_vel.RM_hip
  - obs.joint_vel.RM_knee
  - obs.joint_vel.RM_ankle
  - obs.joint_vel.LR_hip
  - obs.joint_vel.LR_knee
  - obs.joint_vel.LR_ankle
  - obs.joint_vel.RR_hip
  - obs.joint_vel.RR_knee
  - obs.joint_vel.RR_ankle
  - cpg.phase_sin
  - cpg.phase_cos
  - prev_action.0
  - prev_action.1
  - imu.accel.x
  - imu.accel.y
  - imu.accel.z
  rate_hz: 50.0
  window_s: 2.0
  hysteresis: 8
  input: window [1, W, F] float32, oldest row first (raw features; the graph standardises
    them)
  output: probs [1, L] (softmax), labels order
  model: cnn1d-demean-stem4
  sensors: robot
