# SAC vs CrossQ on rocky, fourth round (session 10): configs/algo_study_standstill.yaml with the
# speed weight raised from 7 to 10 (lambda_v; lambda_theta stays 6). CrossQ has missed the
# speed in every round (second round: seed 1 met every other target from 10k steps, at
# 0.086-0.088 m/s); lowering the attitude weight instead (third round, lambda_theta 3) lost the
# standstill start. CrossQ only, seeds 0 and 1, one core each:
#   hexpipe train --terrain rocky --algo crossq --seed S \
#     --config configs/algo_study_standstill_v10.yaml --out runs/rocky-crossq-v10-s<S>
# scored with `benchmarks/bench_train.py --no-throughput --ship-heading-gain 0.5
#   --snapshot-every 5000 --runs runs/rocky-crossq-v10-s<S>`.
steps: 30000
checkpoint_every: 5000
keep_snapshots: true
eval_episodes: 5
env:
  action_mapping:
    filter_alpha: 0.1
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
    lambda_v: 10.0
    speed_scale_mps: 0.02
    speed_window_s: 1.0
  sensors:
    attitude_obs: heading_relative
    bus: lx115200
    lin_vel_source: estimated
    preset: train
  standing_start_prob: 0.5
