# `hexpipe sweep --config` file of the DVC pipeline's sweep stage, TINY: 2 seeds x 300 steps on
# local Ray. The real sweeps: configs/sweep_seeds.yaml, configs/sweep_search.yaml,
# configs/sweep_figure11.yaml (run them with `hexpipe sweep`, docs/scale.md, docs/figure11.md).
base:
  algo: sac
  controller: cpg
  terrain: rocky
  steps: 300
  eval_every: 150
  eval_episodes: 1
  eval_episode_s: 2.0
  checkpoint_every: 150
  sac: {learning_starts: 100}
grid:
  seed: [0, 1]
metric: eval/mean_reward
resources_per_trial: {cpu: 1}
