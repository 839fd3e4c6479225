# Session 14 (2026-12-24) experiment: configs/low-grass-51.yaml (the shipped low-grass recipe
# from scratch on the CPG at 51 cycles/min; its header says why) with the shipping action
# filter (0.1) and heading hold (0.5) inside the training loop and half the starts standing, so
# the policy trains on the loop it ships in and on the start the paper times.
# Reproduce: hexpipe train --terrain low-grass --seed 1 --config configs/low-grass-51-filter.yaml \
#       --out runs/s14-lg-51f-s1
steps: 60000
keep_snapshots: true
checkpoint_every: 10000
env:
  randomization:
    enabled: true
  standing_start_prob: 0.5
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
  cpg:
    rate_cpm: 51.0
  action_mapping:
    filter_alpha: 0.1
    heading_gain: 0.5
