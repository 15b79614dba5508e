# Thesis preset (SPEC §5 hyperparameters exactly): KAMMA 4D with the bimodal drift curriculum, replay 1000000 (thesis Table 5.3).

name: kamma-bd
description: KAMMA 4D, BD curriculum, replay 1000000 (thesis hyperparameters)
task: {action_dim: 4}
curriculum: {kind: bd}
agent:
  algo: kamma
  replay_capacity: 1000000
  core: ddpg
  hidden: [512, 512, 128]
  actor_lr: 0.0003
  critic_lr: 0.001
  lr_final: 1.0
  batch_size: 512
  noise_std: 0.1
  noise_std_max: 0.0
  tau: 0.01
  gamma: 0.999
  updates_per_step: 16
  critic_layernorm: false
  obs_norm: false
  fine_inputs: 0.0
  smooth_temporal: 0.0
  reward_scale: 1.0
  q_bound: false
  actor_preact_penalty: 0.0
  policy_average_steps: 0
train:
  episodes: 5000
