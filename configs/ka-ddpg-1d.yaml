# KA-DDPG, 1D action (one torque for all wheels), no curriculum, 1M replay (thesis Table 5.1).
name: ka-ddpg-1d
description: KA-DDPG 1D, no curriculum, 1M replay
task: {action_dim: 1}
agent: {algo: ka-ddpg, replay_capacity: 1000000}
curriculum: {kind: none}
