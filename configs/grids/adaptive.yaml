# Issue 13: hand over to the learner when it is ready, not on a clock (docs/adaptive.md).
# KAMMA and KAMMA-GV on the project's default core (configs/*.yaml: the AgentConfig defaults),
# each with the thesis's fixed clocks against every adaptive option: the performance-triggered
# schedule (-sched), the clock or sooner once the learner beats the Controller (-early:
# schedule.trigger=earliest), the performance-triggered curriculum (-cur, GV only), the
# Q-filtered expert (-q, KAMMA-Q) and all of them combined (-all). Every variant runs 16 probe pairs (probe.envs
# fixes array shapes), so all 110 agents share one compiled program; the clock variants' probes
# only record the learner-vs-Controller comparison and hand-over episodes beside them.
name: adaptive
seeds: 10
seed: 20
# Applied to every variant before --set: grids checkpoint only at the end, without the replay.
set:
  # The thesis's 5,000 training episodes, half the project default's 10,000: the clock hands over at
  # episode 2,816, and 50 agents at 10,000 would need more than one session's device time.
  - train.episodes=5000
  - probe.envs=16
  - train.checkpoint_every=1000000
  - train.checkpoint_replay=false
variants:
  kamma: configs/kamma.yaml
  kamma-sched: {config: configs/kamma.yaml, set: [schedule.trigger=performance]}
  kamma-early: {config: configs/kamma.yaml, set: [schedule.trigger=earliest]}
  kamma-q: {config: configs/kamma.yaml, set: [agent.expert_q_filter=true]}
  kamma-all:
    config: configs/kamma.yaml
    set: [schedule.trigger=performance, agent.expert_q_filter=true]
  kamma-gv: configs/kamma-gv.yaml
  kamma-gv-sched: {config: configs/kamma-gv.yaml, set: [schedule.trigger=performance]}
  kamma-gv-early: {config: configs/kamma-gv.yaml, set: [schedule.trigger=earliest]}
  kamma-gv-cur: {config: configs/kamma-gv.yaml, set: [curriculum.trigger=performance]}
  kamma-gv-q: {config: configs/kamma-gv.yaml, set: [agent.expert_q_filter=true]}
  kamma-gv-all:
    config: configs/kamma-gv.yaml
    set: [schedule.trigger=performance, curriculum.trigger=performance,
          agent.expert_q_filter=true]
tables:
  kamma: [kamma, kamma-sched, kamma-early, kamma-q, kamma-all, controller]
  kamma-gv: [kamma-gv, kamma-gv-sched, kamma-gv-early, kamma-gv-cur, kamma-gv-q, kamma-gv-all, controller]
