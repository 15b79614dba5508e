# The thesis grid's nine variants (SPEC §8) on the project's default robust core (configs/*.yaml
# take the AgentConfig defaults; see docs/learning.md): 10 seeds each, plus the Controller row.
name: tuned
seeds: 10
seed: 20
# Applied to every variant before --set: grids checkpoint only at the end, without the replay.
set:
  # The thesis's 5,000 training episodes, not the project default's 10,000: measured so
  # (results/tuned).
  - train.episodes=5000
  - train.checkpoint_every=1000000
  - train.checkpoint_replay=false
variants:
  ka-ddpg-1d: configs/ka-ddpg-1d.yaml
  ka-ddpg-2d: configs/ka-ddpg-2d.yaml
  ka-ddpg-4d: configs/ka-ddpg-4d.yaml
  kamma: configs/kamma.yaml
  kamma-il: configs/kamma-il.yaml
  kamma-gv: configs/kamma-gv.yaml
  kamma-bd: configs/kamma-bd.yaml
  kamma-gv-fifo: configs/kamma-gv-fifo.yaml
  kamma-bd-fifo: configs/kamma-bd-fifo.yaml
tables:
  "5.1": [ka-ddpg-1d, ka-ddpg-2d, ka-ddpg-4d]
  "5.2": [kamma, kamma-il, controller]
  "5.3": [kamma-gv, kamma-bd, kamma-gv-fifo, kamma-bd-fifo]
