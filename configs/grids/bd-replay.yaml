# Why KAMMA-BD rises late between its final modes (docs/learning.md, "KAMMA-BD between its
# modes"): the tuned grid's KAMMA-BD (1 M replay, keeps every transition of the 500 k-step run)
# and KAMMA-BD + FIFO (10 k) beside a 200 k replay, which keeps only the last 40 % of the run,
# after the modes have left 1.4-1.8 m/s. Replay capacity is traced, so all 30 agents share one
# compiled program.
name: bd-replay
seeds: 10
seed: 20
# Applied to every variant before --set: as the tuned grid (5,000 episodes, one checkpoint at the
# end, without the replay).
set:
  - train.episodes=5000
  - train.checkpoint_every=1000000
  - train.checkpoint_replay=false
variants:
  kamma-bd: configs/kamma-bd.yaml
  kamma-bd-replay200k: {config: configs/kamma-bd.yaml, set: [agent.replay_capacity=200000]}
  kamma-bd-fifo: configs/kamma-bd-fifo.yaml
tables:
  "bd-replay": [kamma-bd, kamma-bd-replay200k, kamma-bd-fifo, controller]
