# CAPS against chatter where the small CPU size shows it: KAMMA-Q (KAMMA 4D with the Q-filtered
# expert) chattered on seeds 21 and 29 of results/small-cpu-adaptive/4d-q* (smoothness 1.17 and
# 1.12 N^2m^2; the clock's seeds at most 0.22). KAMMA-Q with and without the CAPS terms (weight 1
# each, sigma 0.05), in one program; run it at the small CPU size with probe.envs=16 as the
# adaptive grid does (results/small-cpu-smooth/README.md has the command).
name: smooth-q
seeds: 5
seed: 20
set:
  # The thesis's 5,000 training episodes, not the project default's 10,000: measured so.
  - train.episodes=5000
  # The rows add CAPS to a baseline without it (the project default has the temporal term
  # since 2026-12-18).
  - agent.smooth_temporal=0
  - probe.envs=16
  - train.checkpoint_every=1000000
  - train.checkpoint_replay=false
variants:
  kamma-q: {config: configs/kamma.yaml, set: [agent.expert_q_filter=true]}
  kamma-q-caps-1:
    config: configs/kamma.yaml
    set: [agent.expert_q_filter=true, agent.smooth_temporal=1.0, agent.smooth_spatial=1.0]
tables:
  kamma-q: [kamma-q, kamma-q-caps-1, controller]
