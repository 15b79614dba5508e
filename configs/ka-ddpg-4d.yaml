# KA-DDPG, 4D action (per wheel), no curriculum, 1M replay (thesis Table 5.1: did not converge).
name: ka-ddpg-4d
description: KA-DDPG 4D, no curriculum, 1M replay
task: {action_dim: 4}
agent: {algo: ka-ddpg, replay_capacity: 1000000}
curriculum: {kind: none}
