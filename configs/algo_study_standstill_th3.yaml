# SAC vs CrossQ on rocky, third round (session 10): configs/algo_study_standstill.yaml with the
# attitude weight back at 3 (lambda_theta; the shipped SAC recipe doubled it to keep the heading,
# which the shipped heading hold now keeps). In the second round CrossQ seed 1 met every target
# but the speed from 10k steps on (0.086-0.088 m/s) while far steadier than the open loop: this
# round asks whether a lighter attitude term buys the speed back. CrossQ only, seeds 0 and 1:
#   hexpipe train --terrain rocky --algo crossq --seed S \
#     --config configs/algo_study_standstill_th3.yaml --out runs/rocky-crossq-th3-s<S>
# scored with `benchmarks/bench_train.py --no-throughput --ship-heading-gain 0.5
#   --snapshot-every 10000 --runs runs/rocky-crossq-th3-s0 runs/rocky-crossq-th3-s1`.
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
    lambda_theta: 3.0
    lambda_v: 7.0
    speed_scale_mps: 0.02
    speed_window_s: 1.0
  sensors:
    attitude_obs: heading_relative
    bus: lx115200
    lin_vel_source: estimated
    preset: train
  standing_start_prob: 0.5
