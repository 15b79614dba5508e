# Issue 12: the project default KAMMA-GV with and without domain randomisation, 5 seeds each;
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
tables:
  dr: [kamma-gv, kamma-gv-dr, controller]
