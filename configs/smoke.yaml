# A one-minute CPU check that training, checkpoints and the policy work end to end (learns
# nothing: 4 envs, 8 episodes, tiny networks). python train.py --config configs/smoke.yaml
name: smoke
description: smoke test of the whole pipeline on a CPU, not a thesis variant
agent:
  hidden: [32, 32]
  batch_size: 64
  replay_capacity: 4000
  learning_starts: 64
  updates_per_step: 2
train:
  num_envs: 4
  episodes: 8
  chunk_iterations: 25
  evaluate: false
