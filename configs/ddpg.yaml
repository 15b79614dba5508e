# Plain DDPG, 4D, no expert, no curriculum, 1M replay (the unguided baseline; not in the thesis grid).
name: ddpg
description: DDPG 4D, no expert, 1M replay
task: {action_dim: 4}
agent: {algo: ddpg, replay_capacity: 1000000}
curriculum: {kind: none}
