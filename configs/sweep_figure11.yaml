# Figure 11 at the paper's scale through the sweep (docs/figure11.md): rocky, 3 seeds, 150k env
# steps each, every algorithm (SAC, CrossQ, PPO) on both action spaces (the CPG, 18 joint
# targets). The paper's curves are 4 of the 6 methods: CPG+SAC (its method), joint SAC, PPO on
# joints (Azayev-style), and CPG+CrossQ; the grid is cartesian, so CrossQ on joints and PPO on the
# CPG come with it (a full controller x algorithm design). 18 runs: about 9 h on 2 free cores
# (docs/figure11.md), hours / nodes on a cluster.
#   hexpipe sweep --config configs/sweep_figure11.yaml --out runs/figure11
base:
  terrain: rocky
  steps: 150000
  eval_every: 5000
  checkpoint_every: 10000
grid:
  algo: [sac, crossq, ppo]
  controller: [cpg, joints]
  seed: [0, 1, 2]
metric: eval/mean_reward
resources_per_trial: {cpu: 1}
