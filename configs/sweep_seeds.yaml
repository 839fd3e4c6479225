# `hexpipe sweep --config configs/sweep_seeds.yaml --out runs/sweep-seeds`: the shipped training
# setup (CPG + SAC) on every terrain, three seeds each, for error bars. 9 runs of 40k steps: about
# 1.5 h on 2 cores (two at a time), minutes on a cluster. See docs/scale.md.
base:
  algo: sac
  controller: cpg
  steps: 40000
  env:
    randomization: {enabled: true}
grid:
  terrain: [low-grass, rocky, tall-grass]
  seed: [0, 1, 2]
metric: eval/mean_reward
resources_per_trial: {cpu: 1}
