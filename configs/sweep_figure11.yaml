# Figure 11 at the paper's scale through the sweep: CPG+SAC, joint SAC, PPO (+ PPO on the CPG,
# which the cartesian grid adds) on rocky, 3 seeds, 150k env steps each. 12 runs: many hours on
# 2 cores; on a cluster, hours / nodes. `python scripts/figure11.py`-style plots come from
# DIR/curves.png (mean and band over seeds per algo x controller).
base:
  terrain: rocky
  steps: 150000
  eval_every: 5000
  checkpoint_every: 10000
grid:
  algo: [sac, ppo]
  controller: [cpg, joints]
  seed: [0, 1, 2]
metric: eval/mean_reward
resources_per_trial: {cpu: 1}
