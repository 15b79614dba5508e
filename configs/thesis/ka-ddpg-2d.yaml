# Thesis preset (SPEC §5 hyperparameters exactly): KA-DDPG, 2D action (left, right), no curriculum, 1M replay (thesis Table 5.1).

name: ka-ddpg-2d
description: KA-DDPG 2D, no curriculum, 1M replay (thesis hyperparameters)
task: {action_dim: 2}
curriculum: {kind: none}
agent:
  algo: ka-ddpg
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
