# Reward weight and learning rate by Optuna (TPE), every sampled setting on two seeds:
# 8 settings x 2 seeds = 16 runs of 20k steps. ASHA stops weak runs at their eval points.
base:
  terrain: rocky
  steps: 20000
  eval_every: 2500
grid:
  seed: [0, 1]
search:
  sac.learning_rate: {loguniform: [1.0e-4, 1.0e-3]}
  env.reward.lambda_theta: {uniform: [1.0, 5.0]}
num_samples: 8
metric: eval/mean_reward
mode: max
scheduler: asha
resources_per_trial: {cpu: 1}
