# KAMMA-IL: KAMMA's expert mask, guiding reward only, 4D, no curriculum, 1M replay (Table 5.2).
name: kamma-il
description: KAMMA-IL 4D, no curriculum, 1M replay
task: {action_dim: 4}
agent: {algo: kamma-il, replay_capacity: 1000000}
curriculum: {kind: none}
