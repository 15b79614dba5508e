# KAMMA 4D with the growing variance curriculum, replay 1000000 (thesis Table 5.3).
name: kamma-gv
description: KAMMA 4D, GV curriculum, replay 1000000
task: {action_dim: 4}
agent: {algo: kamma, replay_capacity: 1000000}
curriculum: {kind: gv}
