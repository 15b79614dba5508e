# Issue 12 on the current project default: the DR presets as a user trains them (configs/dr/:
# fine inputs, CAPS temporal term, averaged actor, privileged critic), KAMMA-GV and KAMMA 4D,
# 5 seeds each in one program. Their non-DR twins are seeds 20-24 of results/gpu-project-default
# (configs/kamma-gv.yaml and configs/kamma.yaml, the same seeds). At small size this learner was
# level with the Controller on the shift suite (results/small-cpu-asym-dr). Evaluate each on the
# shift suite afterwards (python -m kamma_jax.evaluate RUN --suite robustness).
# kamma-gv-dr-integral adds the error integrals to the inputs (task.obs_error_integral; at small
# size over 10 seeds: halved damping 1.006x the Controller vs the preset's 1.046x,
# results/small-cpu-dr-integral-seeds25); its inputs differ, so it trains as a second program.
name: dr-default
seeds: 5
seed: 20
set:
  - train.checkpoint_every=1000000
  - train.checkpoint_replay=false
variants:
  kamma-gv-dr: configs/dr/kamma-gv.yaml
  kamma-dr: configs/dr/kamma.yaml
  kamma-gv-dr-integral:
    config: configs/dr/kamma-gv.yaml
    set:
      - task.obs_error_integral=true
  # The wide DR preset (issue 12): the integral variant on 0.5-2.5 m/s commands for 10,000
  # episodes, as results/gpu-drwide and gpu-drwide25 trained it (they ran it as
  # kamma-gv-dr-integral with --episodes and --set); its longer run makes it a program of its own.
  kamma-gv-dr-wide: configs/dr/kamma-gv-wide.yaml
tables:
  dr: [kamma-gv-dr, kamma-dr, kamma-gv-dr-integral, kamma-gv-dr-wide, controller]
