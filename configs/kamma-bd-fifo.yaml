# KAMMA 4D with the bimodal drift curriculum, replay 10000 (thesis Table 5.3).
name: kamma-bd-fifo
description: KAMMA 4D, BD curriculum, replay 10000
task: {action_dim: 4}
agent: {algo: kamma, replay_capacity: 10000}
curriculum: {kind: bd}
