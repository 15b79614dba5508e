- name: default
  seeds:
  - 25
  - 26
  - 27
  - 28
  - 29
  config:
    name: default
    description: KAMMA 4D, no curriculum, 1M replay
    robot:
      mass: 25.0
      track_width: 0.5
      front_axle: 0.2075
      rear_axle: 0.2075
      wheel_radius: 0.1175
      wheel_mass: 0.5
      yaw_inertia: 1.05
      wheel_inertia: 0.85
      friction: 0.85
      wheel_damping: 0.04
      torque_min: 0.0
      torque_max: 3.0
      physics_hz: 600
      control_hz: 10
      episode_steps: 100
      wheel_geom: sphere
      friction_cone: elliptic
      solver_iterations: 4
      ls_iterations: 8
      arena_half_size: 50.0
      flip_cos: 0.5
    task:
      action_dim: 4
      w_track: 25.0
      k_omega: 5.0
      w_acc: 0.02
      w_torque: 0.09
      bonus: 0.2
      eps_v: 0.01
      eps_omega: 0.01
      v_cmd_low: 1.0
      v_cmd_high: 2.0
      omega_cmd: 0.0
      expert_kp: 0.035
      expert_komega: 0.665
      obs_noise_v: 0.0
      obs_noise_omega: 0.0
      obs_torques: false
      obs_error_integral: false
      error_integral_band: 0.2
      error_integral_limit: 0.5
    randomization:
      enabled: false
      mass_scale:
      - 0.8
      - 1.2
      friction_scale:
      - 0.7
      - 1.1
      damping_scale:
      - 0.5
      - 1.5
      inertia_scale:
      - 0.8
      - 1.2
      torque_gain:
      - 0.9
      - 1.1
      noise_v:
      - 0.0
      - 0.02
      noise_omega:
      - 0.0
      - 0.02
      latency_prob: 0.25
    agent:
      algo: kamma
      hidden:
      - 128
      - 128
      actor_lr: 0.0003
      critic_lr: 0.001
      lr_final: 1.0
      batch_size: 256
      replay_capacity: 100000
      noise_std: 0.1
      tau: 0.01
      gamma: 0.99
      updates_per_step: 32
      n_step: 1
      learning_starts: 2048
      guide_norm: norm
      core: td3
      critics: 2
      critic_layernorm: true
      critic_privileged: false
      obs_norm: true
      fine_inputs: 10.0
      reward_scale: 0.1
      q_bound: true
      actor_preact_penalty: 0.01
      smooth_temporal: 1.0
      smooth_spatial: 0.0
      smooth_sigma: 0.05
      noise_std_max: 0.0
      target_noise: 0.1
      target_noise_clip: 0.25
      policy_delay: 2
      bootstrap_truncation: true
      expert_q_filter: false
      policy_average_steps: 200
    schedule:
      kind: linear
      decay_steps: 20000
      stages: 4
      trigger: clock
      p_max: 0.9
      p_min: 0.0
      p_step: 0.1
      handover_ratio: 1.1
      takeback_ratio: 1.5
    curriculum:
      kind: none
      horizon_steps: 20000
      v_low: 1.0
      v_high: 2.0
      gv_sigma_start: 0.05
      gv_sigma_end: 0.5
      gv_stages: 0
      bd_std: 0.05
      trigger: clock
      level_step: 0.1
      advance_ratio: 1.1
    probe:
      envs: 0
      window: 8
    train:
      num_envs: 32
      episodes: 640
      num_seeds: 1
      seed: 20
      chunk_iterations: 100
      checkpoint_every: 1000000
      keep_checkpoints: 2
      checkpoint_replay: false
      evaluate: true
      eval_commands: 50
