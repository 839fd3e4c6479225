# SAC vs CrossQ on rocky, fifth round (session 11, issue 11 item 3): the second round's recipe
# (configs/algo_study_standstill.yaml) with the shipped heading hold (0.5 / rad) inside the
# training loop (learn.wrappers.HeadingHoldInLoop). Why: under that recipe CrossQ finds a walk
# the reward prefers to v_tar, with the attitude term (yaw included) outweighing the speed term
# (docs/method.md "What the reward says about CrossQ's slow walk"); with the hold steering the
# yaw, less of the attitude term is the policy's to win by walking slowly.
# Each run: `hexpipe train --terrain rocky --algo crossq --seed S
#   --config configs/algo_study_hold.yaml --out runs/rocky-crossq-hold-s<S>`, scored with
#   `benchmarks/bench_train.py --no-throughput --ship-heading-gain 0.5 --snapshot-every 5000`.
steps: 30000
checkpoint_every: 5000
keep_snapshots: true
eval_episodes: 5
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
    lambda_v: 7.0
    speed_scale_mps: 0.02
    speed_window_s: 1.0
  sensors:
    attitude_obs: heading_relative
    bus: lx115200
    lin_vel_source: estimated
    preset: train
  standing_start_prob: 0.5
