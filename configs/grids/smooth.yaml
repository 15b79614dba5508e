# Issue 10: three of KAMMA 4D's ten default seeds chatter at full size (results/gpu-anneal:
# smoothness 0.55, 1.81 and 6.88 N^2m^2 against the Controller's 0.015, its three worst trackers).
# CAPS (Mysore et al. 2021) in the actor loss: the mean squared change of mu from a state to its
# stored successor (temporal) and under noise of std 0.05 on the normalised state (spatial), at
# two weights; and the actor's pre-activation penalty at 5x the default (without it, 6 of 10
# small-size seeds chatter: results/small-cpu-preact0); beside the default without CAPS on the
# same seeds (20-29, those of results/gpu-anneal). The weights are traced data: all 40 agents
# share one compiled program.
name: smooth
seeds: 10
seed: 20
set:
  # The thesis's 5,000 training episodes, not the project default's 10,000: measured so.
  - train.episodes=5000
  # The rows add CAPS to a baseline without it (the project default has the temporal term
  # since 2026-12-18).
  - agent.smooth_temporal=0
  - train.checkpoint_every=1000000
  - train.checkpoint_replay=false
variants:
  kamma: configs/kamma.yaml
  kamma-caps-0.1:
    config: configs/kamma.yaml
    set: [agent.smooth_temporal=0.1, agent.smooth_spatial=0.1]
  kamma-caps-1:
    config: configs/kamma.yaml
    set: [agent.smooth_temporal=1.0, agent.smooth_spatial=1.0]
  kamma-preact-0.05: {config: configs/kamma.yaml, set: [agent.actor_preact_penalty=0.05]}
tables:
  kamma: [kamma, kamma-caps-0.1, kamma-caps-1, kamma-preact-0.05, controller]
