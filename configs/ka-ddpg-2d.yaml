# KA-DDPG, 2D action (left, right), no curriculum, 1M replay (thesis Table 5.1).
name: ka-ddpg-2d
description: KA-DDPG 2D, no curriculum, 1M replay
task: {action_dim: 2}
agent: {algo: ka-ddpg, replay_capacity: 1000000}
curriculum: {kind: none}
