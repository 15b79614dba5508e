# KAMMA-GV with every adaptive option of issue 13 (docs/adaptive.md), the fields at their
# defaults spelled out: hand-over and curriculum on the learner's probe performance, the
# expert Q-filtered (KAMMA-Q). The thesis's clocks are configs/kamma-gv.yaml.
name: kamma-gv-adaptive
description: KAMMA-Q 4D, performance-triggered schedule and GV curriculum, replay 1000000
task: {action_dim: 4}
agent: {algo: kamma, replay_capacity: 1000000, expert_q_filter: true}
probe:
  envs: 16            # probe pairs per agent: noise-free learner vs Controller, same commands
  window: 8           # probe episodes per decision
schedule:
  trigger: performance
  p_max: 0.9          # start and ceiling of p
  p_min: 0.0          # floor: the expert is handed over once p reaches it
  p_step: 0.1
  handover_ratio: 1.1 # p steps down when learner error <= 1.1 x Controller's
  takeback_ratio: 1.5 # p steps up when learner error > 1.5 x Controller's
curriculum:
  kind: gv
  trigger: performance
  level_step: 0.1     # GV progress per passed decision
  advance_ratio: 1.1  # widen when learner error <= 1.1 x Controller's
