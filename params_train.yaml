# `hexpipe train --config` file of the DVC pipeline's train stage (any TrainConfig key,
# hexpipe/learn/config.py); the terrain comes from params.yaml. TINY: a few hundred steps, so
# `make pipeline` stays a few minutes. The shipped models: steps 45000, defaults otherwise.
algo: sac            # sac | ppo | crossq
controller: cpg      # cpg | joints
steps: 400
seed: 0
eval_every: 200      # two evaluations -> evaluations.csv has two rows (the dvc plot)
eval_episodes: 1
eval_episode_s: 2.0
checkpoint_every: 200
sac:
  learning_starts: 100
