# A two-variant grid small enough for CPU tests and notebooks (about 3 minutes on a 2-core CPU,
# mostly compilation; it trains too little to learn, and evaluates on 5 of SPEC §7's 50 ramp
# commands).
name: tiny
seeds: 1
seed: 20
set:
  - agent.hidden=[32, 32]
  - agent.batch_size=64
  - agent.learning_starts=64
  - agent.updates_per_step=1
  - agent.replay_capacity=4000
  - train.num_envs=4
  # 200 Hz physics: a third of the CPU step; the Controller's ramp errors equal 600 Hz's to 1e-4 m/s
  - robot.physics_hz=200
  - train.episodes=8
  - train.chunk_iterations=50
  - train.checkpoint_every=1000000
  - train.checkpoint_replay=false
  - train.eval_commands=5
variants:
  kamma: configs/kamma.yaml
  kamma-il: configs/kamma-il.yaml
tables:
  "5.2": [kamma, kamma-il, controller]
