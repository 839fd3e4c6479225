# Session 14 (2026-12-24) experiment: the shipped low-grass recipe (configs/shipped.yaml) from
# scratch on the CPG at 51 cycles/min, the rate at which the open-loop CPG behind the heading
# hold walks v_tar on low grass (models/low-grass/tuned_cpg.yaml; docs/method.md "The baseline
# \"tuned CPG + hold\""). Why: the shipped policy's one learned habit on low grass is a gait-rate
# offset (mean a0 -0.27 = 52 cycles/min); on this CPG the action 0 already walks v_tar, so what
# the policy learns is only what the tuned CPG lacks. Snapshots every 10k for screening on
# terrain seeds 900040-900049 (the trainer validates on 800000..).
# configs/low-grass-51-filter.yaml: the same with the shipping filter (0.1) and hold (0.5) in
# the training loop and half the starts standing.
# Reproduce: hexpipe train --terrain low-grass --seed 0 --config configs/low-grass-51.yaml \
#       --out runs/s14-lg-51-s0
steps: 60000
keep_snapshots: true
checkpoint_every: 10000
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
  cpg:
    rate_cpm: 51.0
