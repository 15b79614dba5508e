# The KAMMA-GV DR preset (configs/dr/kamma-gv.yaml: the same ranges, privileged critic) with the
# observed errors' running integrals as two more inputs, trained on 0.5-2.5 m/s commands (GV
# widening to sigma 1.0) for the project default's 10,000 episodes: the preset that is at or below
# the Controller on average under every shift of the robustness suite at 10 seeds, the wide ramp
# included (0.947-0.970x; 9/10 seeds in every row: results/gpu-drwide25). Against
# configs/dr/kamma-gv.yaml it is rougher (smoothness median 0.035 against 0.017 N²m²; Controller
# 0.015) and takes twice the training.
name: kamma-gv-dr-wide
description: KAMMA 4D, GV curriculum, replay 1000000, domain randomisation, error integrals, 0.5-2.5 m/s commands
task: {action_dim: 4, obs_error_integral: true, v_cmd_low: 0.5, v_cmd_high: 2.5}
agent: {algo: kamma, replay_capacity: 1000000, critic_privileged: true}
curriculum: {kind: gv, v_low: 0.5, v_high: 2.5, gv_sigma_end: 1.0}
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
train: {episodes: 10000}
