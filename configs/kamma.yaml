# KAMMA, 4D action space, no curriculum, 1M replay (thesis Table 5.2).
name: kamma
description: KAMMA 4D, no curriculum, 1M replay
task:
  action_dim: 4
agent:
  algo: kamma
  replay_capacity: 1000000
curriculum:
  kind: none
