# SAC vs CrossQ on rocky, second round (session 10, issue 11 item 3): the shipped rocky
# policy's recipe (configs/rocky-finetune-standstill.yaml: knee lift 0.55, the action filter
# 0.1 inside the loop, half the episodes standing, the sharper speed peak, lambda_theta 6) from
# scratch instead of fine-tuned, 30 000 env steps (the issue's CrossQ goal), a kept policy
# snapshot every 5 000. The first round (configs/algo_study.yaml) trained the knee-0.45 gait,
# whose open loop walks 0.081 m/s on rocks: both algorithms stayed near it. Scored with the
# shipped heading hold: `benchmarks/bench_train.py --runs ... --ship-heading-gain 0.5`.
# Each run: `hexpipe train --terrain rocky --algo {sac,crossq} --seed S
#   --config configs/algo_study_standstill.yaml --out runs/rocky-<algo>-standstill-s<S>`
# (scripts/algo_study.sh with CONFIG=configs/algo_study_standstill.yaml TAG=standstill).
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
    lambda_v: 7.0
    speed_scale_mps: 0.02
    speed_window_s: 1.0
  sensors:
    attitude_obs: heading_relative
    bus: lx115200
    lin_vel_source: estimated
    preset: train
  standing_start_prob: 0.5
