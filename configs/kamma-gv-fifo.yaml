# KAMMA 4D with the growing variance curriculum, replay 10000 (thesis Table 5.3).
name: kamma-gv-fifo
description: KAMMA 4D, GV curriculum, replay 10000
task: {action_dim: 4}
agent: {algo: kamma, replay_capacity: 10000}
curriculum: {kind: gv}
