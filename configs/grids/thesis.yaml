# The thesis grid (SPEC §8) with the thesis hyperparameters (configs/thesis/): 9 learner variants x 10 seeds, plus the Controller row.
name: thesis
seeds: 10
seed: 20
# Applied to every variant before --set: grids checkpoint only at the end, without the replay.
set:
  - train.checkpoint_every=1000000
  - train.checkpoint_replay=false
variants:
  ka-ddpg-1d: configs/thesis/ka-ddpg-1d.yaml
  ka-ddpg-2d: configs/thesis/ka-ddpg-2d.yaml
  ka-ddpg-4d: configs/thesis/ka-ddpg-4d.yaml
  kamma: configs/thesis/kamma.yaml
  kamma-il: configs/thesis/kamma-il.yaml
  kamma-gv: configs/thesis/kamma-gv.yaml
  kamma-bd: configs/thesis/kamma-bd.yaml
  kamma-gv-fifo: configs/thesis/kamma-gv-fifo.yaml
  kamma-bd-fifo: configs/thesis/kamma-bd-fifo.yaml
tables:
  "5.1": [ka-ddpg-1d, ka-ddpg-2d, ka-ddpg-4d]
  "5.2": [kamma, kamma-il, controller]
  "5.3": [kamma-gv, kamma-bd, kamma-gv-fifo, kamma-bd-fifo]
