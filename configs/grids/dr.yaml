# Issue 12: the project default KAMMA-GV with and without domain randomisation, 5 seeds each, and
# KAMMA 4D under DR (the default's KAMMA 4D beats the Controller's median on the nominal robot:
# results/gpu-anneal; its non-DR twin is that run's `kamma` row, seeds 20-24);
# KAMMA 4D with only DR's observation noise (every physics range at 1, no latency) separates what
# the noise does (the non-DR policies fail under it) from what the physics ranges cost on the
# nominal robot (KAMMA 4D under full DR: 0.038 m/s at the median, results/gpu-dr4d);
# evaluate each on the shift suite afterwards (python -m kamma_jax.evaluate RUN --suite robustness).
name: dr
seeds: 5
seed: 20
set:
  # The thesis's 5,000 training episodes, not the project default's 10,000: its rows were measured
  # so.
  - train.episodes=5000
  # Normalised observations only, no CAPS: these rows continue the DR series measured before fine
  # inputs and the CAPS temporal term became the default (results/gpu-dr, results/gpu-dr4d,
  # results/gpu-anneal); the default's fine inputs and CAPS under DR are measured at small size
  # in results/small-cpu-dr-fine (docs/learning.md).
  - agent.fine_inputs=0
  - agent.smooth_temporal=0
  # and with the plain critic (the DR presets' critic_privileged came later, 2026-12-18):
  # kamma-noise-dr-asym turns it back on.
  - agent.critic_privileged=false
  - train.checkpoint_every=1000000
  - train.checkpoint_replay=false
variants:
  kamma-gv: configs/kamma-gv.yaml
  kamma-gv-dr: configs/dr/kamma-gv.yaml
  kamma-dr: configs/dr/kamma.yaml
  kamma-noise-dr:
    config: configs/dr/kamma.yaml
    set:
      - "randomization.mass_scale=[1, 1]"
      - "randomization.friction_scale=[1, 1]"
      - "randomization.damping_scale=[1, 1]"
      - "randomization.inertia_scale=[1, 1]"
      - "randomization.torque_gain=[1, 1]"
      - randomization.latency_prob=0
  # The same with a critic that sees the noise-free observation (agent.critic_privileged): is
  # the noise's cost the critic's noisy view of the state? Packs with kamma-noise-dr.
  kamma-noise-dr-asym:
    config: configs/dr/kamma.yaml
    set:
      - "randomization.mass_scale=[1, 1]"
      - "randomization.friction_scale=[1, 1]"
      - "randomization.damping_scale=[1, 1]"
      - "randomization.inertia_scale=[1, 1]"
      - "randomization.torque_gain=[1, 1]"
      - randomization.latency_prob=0
      - agent.critic_privileged=true
tables:
  dr: [kamma-gv, kamma-gv-dr, kamma-dr, kamma-noise-dr, kamma-noise-dr-asym, controller]
