# CrossQ on low grass with the action filter and the heading hold in the loop (session 12,
# issue 11 items 1 and 3): the fifth round's rocky recipe (configs/algo_study_hold.yaml) on low
# grass, with the shipped low-grass policy's reward and gait (configs/shipped.yaml: speed scale
# 0.05, lambda_theta 3; the default knee lift). Why: the shipped low-grass policy misses only the
# start from standstill (1.36 s against the paper's 1.2), and that time is the action it gives
# while the CPG grows, which the filter (set after its training) carries on for 0.16 s
# (docs/method.md "Low grass from standstill: where the time goes"); trained with the filter in
# the loop and half the starts standing, the policy sees what that action costs.
# Each run: `hexpipe train --terrain low-grass --algo crossq --seed S
#   --config configs/low-grass-crossq-hold.yaml --out runs/low-grass-crossq-hold-s<S>`, scored with
#   `benchmarks/bench_train.py --no-throughput --snapshot-every 5000`.
steps: 30000
checkpoint_every: 5000
keep_snapshots: true
eval_episodes: 5
env:
  action_mapping:
    filter_alpha: 0.1
    heading_gain: 0.5
  randomization:
    enabled: true
  reward:
    fall_penalty: 50.0
    lambda_action_rate: 1.0
    lambda_theta: 3.0
    lambda_v: 7.0
    speed_scale_mps: 0.05
    speed_window_s: 1.0
  sensors:
    attitude_obs: heading_relative
    bus: lx115200
    lin_vel_source: estimated
    preset: train
  standing_start_prob: 0.5
