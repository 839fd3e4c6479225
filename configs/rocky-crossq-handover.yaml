# CrossQ on rocky with handover starts (session 12, issue 11 items 1 and 3; issue 14): the fifth
# round's recipe (configs/algo_study_hold.yaml: CrossQ, the heading hold in the loop, half the
# starts standing) where half the training episodes start mid-walk under the shipped low-grass
# or tall-grass policy (learn.handover): it leads for 1-4 s on the rocky terrain, then hands
# over as the switcher does (10-tick cross-fade of the action and the CPG mapping). Why: the
# fifth round's CrossQ policy met the acceptance alone but took over from the low-grass policy
# on the course worse than the SAC one, and the switched set lost issue 14's gain
# (docs/method.md "Fifth round").
# Each run: `hexpipe train --terrain rocky --algo crossq --seed S
#   --config configs/rocky-crossq-handover.yaml --out runs/rocky-crossq-ho-s<S>`, scored with
#   `benchmarks/bench_train.py --no-throughput --ship-heading-gain 0.5 --snapshot-every 5000`.
steps: 30000
checkpoint_every: 5000
keep_snapshots: true
eval_episodes: 5
handover:
  policies: [models/low-grass, models/tall-grass]
  prob: 0.5
  min_s: 1.0
  max_s: 4.0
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
