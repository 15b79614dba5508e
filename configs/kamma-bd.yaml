# KAMMA 4D with the bimodal drift curriculum, replay 1000000 (thesis Table 5.3).
name: kamma-bd
description: KAMMA 4D, BD curriculum, replay 1000000
task: {action_dim: 4}
agent: {algo: kamma, replay_capacity: 1000000}
curriculum: {kind: bd}
