# KAMMA 4D, GV curriculum, replay 10000 on the project default core, trained under domain randomisation
# (ranges cover the robustness suite of kamma_jax/robustness.py: mass +/-20 %, friction 0.7-1.0,
# damping x0.5-x2, torque gain 0.9, observation noise, one step of latency). The critic sees
# the noise-free observation (agent.critic_privileged: results/small-cpu-asym-dr,
# docs/learning.md).
name: kamma-gv-fifo-dr
description: KAMMA 4D, GV curriculum, replay 10000, domain randomisation
task: {action_dim: 4}
agent: {algo: kamma, replay_capacity: 10000, critic_privileged: true}
curriculum: {kind: gv}
randomization:
  enabled: true
  mass_scale: [0.75, 1.25]
  friction_scale: [0.75, 1.25]
  damping_scale: [0.4, 2.2]
  inertia_scale: [0.8, 1.2]
  torque_gain: [0.85, 1.1]
  noise_v: [0.0, 0.06]
  noise_omega: [0.0, 0.06]
  latency_prob: 0.25
# The thesis's 5,000 training episodes, as the DR presets were measured (results/dr-default);
# the project default's 10,000 were measured without DR (results/gpu-long).
train: {episodes: 5000}
