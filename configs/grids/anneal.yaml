# Issue 10: does annealing both learning rates close the last gap to the Controller? The project
# default (AgentConfig defaults, 64 updates per step) at full size for KAMMA 4D, and KAMMA 4D and
# KAMMA-GV with both learning rates annealed along a cosine to 0.1x (FastTD3's 3e-4 -> 3e-5), 10
# seeds each (20-29, the seeds of results/gpu-tuned-gv, whose KAMMA-GV is the constant-rate
# twin). lr_final is traced data: all 30 agents share one compiled program.
name: anneal
seeds: 10
seed: 20
set:
  # The thesis's 5,000 training episodes, not the project default's 10,000: measured so
  # (results/gpu-anneal).
  - train.episodes=5000
  - train.checkpoint_every=1000000
  - train.checkpoint_replay=false
variants:
  kamma: configs/kamma.yaml
  kamma-lrcos: {config: configs/kamma.yaml, set: [agent.lr_final=0.1]}
  kamma-gv-lrcos: {config: configs/kamma-gv.yaml, set: [agent.lr_final=0.1]}
tables:
  kamma: [kamma, kamma-lrcos, controller]
  kamma-gv: [kamma-gv-lrcos, controller]
