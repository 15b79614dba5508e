# Issue 12: the project default KAMMA-GV with and without domain randomisation, 5 seeds each, and
# KAMMA 4D under DR (the default's KAMMA 4D beats the Controller's median on the nominal robot:
# results/gpu-anneal; its non-DR twin is that run's `kamma` row, seeds 20-24);
# evaluate both on the shift suite afterwards (python -m kamma_jax.evaluate RUN --suite robustness).
name: dr
seeds: 5
seed: 20
set:
  - train.checkpoint_every=1000000
  - train.checkpoint_replay=false
variants:
  kamma-gv: configs/kamma-gv.yaml
  kamma-gv-dr: configs/dr/kamma-gv.yaml
  kamma-dr: configs/dr/kamma.yaml
tables:
  dr: [kamma-gv, kamma-gv-dr, kamma-dr, controller]
