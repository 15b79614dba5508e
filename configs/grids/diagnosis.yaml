# Issue 10's diagnosis: KAMMA 4D (no curriculum, 1M replay, SPEC §5 hyperparameters) with one
# mechanism changed per row, then the robust combination, then the default with one ingredient
# out. All rows share one compiled program (agent.critics=2 everywhere: the ddpg rows train a
# second, unused critic head) but the last three, which change array shapes. `robust` is
# the default core on the thesis file; `default` and `default-gv` are configs/kamma.yaml and
# configs/kamma-gv.yaml (AgentConfig defaults but fine inputs and CAPS) at the grid's 16 updates
# per step.
name: diagnosis
seeds: 5
seed: 20
set:
  # The thesis's 5,000 training episodes, not the project default's 10,000: its rows were measured
  # so; the `long` job step passes --episodes 10000.
  - train.episodes=5000
  - agent.critics=2
  # The diagnosis is of the core on normalised observations alone and without CAPS (its rows
  # predate the fine inputs and the CAPS temporal term of the project default); the `fine` rows
  # add the fine inputs back.
  - agent.fine_inputs=0
  - agent.smooth_temporal=0
  # The thesis's 16 updates per vectorised step for every row, so they all share one program:
  # `default` / `default-gv` are the default core at 16 updates, `default-upd64` at the project
  # default's 64 updates (docs/learning.md), all three without fine inputs.
  - agent.updates_per_step=16
  - train.checkpoint_every=1000000
  - train.checkpoint_replay=false
variants:
  thesis: configs/thesis/kamma.yaml
  gamma-0.99: {config: configs/thesis/kamma.yaml, set: [agent.gamma=0.99]}
  gamma-0.97: {config: configs/thesis/kamma.yaml, set: [agent.gamma=0.97]}
  reward-x0.1: {config: configs/thesis/kamma.yaml, set: [agent.reward_scale=0.1]}
  obs-norm: {config: configs/thesis/kamma.yaml, set: [agent.obs_norm=true]}
  q-bound: {config: configs/thesis/kamma.yaml, set: [agent.q_bound=true]}
  preact-0.01: {config: configs/thesis/kamma.yaml, set: [agent.actor_preact_penalty=0.01]}
  trunc-terminal: {config: configs/thesis/kamma.yaml, set: [agent.bootstrap_truncation=false]}
  noise-per-env: {config: configs/thesis/kamma.yaml, set: [agent.noise_std=0.05, agent.noise_std_max=0.4]}
  handover-150k: {config: configs/thesis/kamma.yaml, set: [schedule.decay_steps=150000]}
  td3: {config: configs/thesis/kamma.yaml, set: [agent.core=td3]}
  layernorm: {config: configs/thesis/kamma.yaml, set: [agent.critic_layernorm=true]}
  robust:
    config: configs/thesis/kamma.yaml
    set: [agent.core=td3, agent.critic_layernorm=true, agent.obs_norm=true, agent.gamma=0.99,
          agent.reward_scale=0.1, agent.q_bound=true, agent.actor_preact_penalty=0.01]
  robust-noise:
    config: configs/thesis/kamma.yaml
    set: [agent.core=td3, agent.critic_layernorm=true, agent.obs_norm=true, agent.gamma=0.99,
          agent.reward_scale=0.1, agent.q_bound=true, agent.actor_preact_penalty=0.01,
          agent.noise_std=0.05, agent.noise_std_max=0.4]
  # The default core (AgentConfig defaults) at 16 updates, 10 seeds, KAMMA 4D and KAMMA-GV.
  default: {config: configs/kamma.yaml, seeds: 10}
  default-gv: {config: configs/kamma-gv.yaml, seeds: 10}
  # The default with one ingredient taken out (is each one needed?).
  default-ddpg: {config: configs/kamma.yaml, set: [agent.core=ddpg]}
  default-no-layernorm: {config: configs/kamma.yaml, set: [agent.critic_layernorm=false]}
  default-no-obs-norm: {config: configs/kamma.yaml, set: [agent.obs_norm=false]}
  default-no-q-bound: {config: configs/kamma.yaml, set: [agent.q_bound=false]}
  # Exploration noise on the default core: at the small CPU size half the noise (0.05) held
  # speed worse on every seed (results/small-cpu-upd32-noise0.05), so these test more of it.
  default-noise0.2: {config: configs/kamma.yaml, set: [agent.noise_std=0.2]}
  default-noise-per-env: {config: configs/kamma.yaml, set: [agent.noise_std=0.05, agent.noise_std_max=0.4]}
  # Updates per env step (64: the project default), batch size and n-step returns (other
  # array shapes: each its own compiled program).
  default-upd64: {config: configs/kamma.yaml, set: [agent.updates_per_step=64]}
  default-batch2048: {config: configs/kamma.yaml, set: [agent.batch_size=2048]}
  default-nstep3: {config: configs/kamma.yaml, set: [agent.n_step=3]}
  # The project default itself (fine inputs, agent.fine_inputs: tanh(10 obs / std) beside the
  # normalised observation, and CAPS's temporal term, agent.smooth_temporal: 1) at its 64
  # updates, 10 seeds, KAMMA 4D and KAMMA-GV. At the small CPU size fine inputs took every
  # KAMMA 4D seed below the Controller and CAPS made the torques several times smoother at equal
  # tracking (docs/learning.md); compare with default-upd64. Their own program (wider network
  # input).
  # `&project`: the three settings the grid-level `set` turns off for the older rows, back at the
  # project default's values; the later project-default rows splice them in with `*project`.
  project-default:
    config: configs/kamma.yaml
    seeds: 10
    set: &project [agent.updates_per_step=64, agent.fine_inputs=10, agent.smooth_temporal=1]
  project-default-gv:
    config: configs/kamma-gv.yaml
    seeds: 10
    set: *project
  # The project default with the observed errors' running integrals as two more inputs
  # (task.obs_error_integral, as kamma-gv-dr-integral of configs/grids/dr-default.yaml has them):
  # under DR they took the steady-state error at the median seed from 0.020 to 0.012 and the
  # best seed to 0.341 m/s (results/dr-default); do they take the non-DR default to issue 10's
  # best seed <= 0.340 and KAMMA-GV's steady state <= 0.03? Their own program (wider input).
  project-default-integral:
    config: configs/kamma.yaml
    seeds: 10
    set: [*project, task.obs_error_integral=true]
  project-default-gv-integral:
    config: configs/kamma-gv.yaml
    seeds: 10
    set: [*project, task.obs_error_integral=true]
  # The project default with one core ingredient taken out, seeds 20-24 (job step
  # `ablation-default`, at the default's 10,000 episodes beside results/gpu-long): at 16 updates
  # without fine inputs and CAPS no single one was needed (results/gpu-ablation). Observation
  # normalisation is not among them: the fine inputs are built on it.
  project-default-ddpg:
    config: configs/kamma.yaml
    set: [*project, agent.core=ddpg]
  project-default-no-layernorm:
    config: configs/kamma.yaml
    set: [*project, agent.critic_layernorm=false]
  project-default-no-q-bound:
    config: configs/kamma.yaml
    set: [*project, agent.q_bound=false]
  # The project default at 1,024 envs per agent with the default's 64 updates per vectorised step
  # (a quarter of its updates per env step) and the shipped average over the default's 51 k env
  # steps, 10 seeds (job step `envs1024`, at 10,000 episodes beside results/gpu-long): on an H200
  # this shape reached the Controller's ramp error in 49.4 s against the default's 114.6 s
  # (benchmarks/RESULTS.md §8, 2026-12-25, 3 seeds); after its 10,000 episodes (results/gpu-envs1024)
  # KAMMA 4D ends worse (P 0.22), KAMMA-GV within noise (P 0.40).
  project-default-1024:
    config: configs/kamma.yaml
    seeds: 10
    set: [*project, train.num_envs=1024, agent.policy_average_steps=50]
  project-default-gv-1024:
    config: configs/kamma-gv.yaml
    seeds: 10
    set: [*project, train.num_envs=1024, agent.policy_average_steps=50]
  # The same with the expert's decay and GV's horizon over 100 k env steps instead of 300 k (job
  # step `envs1024h`): at 256 envs that hand-over reached the Controller in 62.4 s against 114.6
  # (RESULTS.md §8, 3 seeds). Together with 1,024 envs (results/gpu-envs1024, 2026-12-25, H200):
  # KAMMA 4D ends as the 256-env default (P 0.51) in 0.31x its time, KAMMA-GV worse (P 0.04).
  project-default-1024-handover100k:
    config: configs/kamma.yaml
    seeds: 10
    set: [*project, train.num_envs=1024, agent.policy_average_steps=50,
          schedule.decay_steps=100000, curriculum.horizon_steps=100000]
  project-default-gv-1024-handover100k:
    config: configs/kamma-gv.yaml
    seeds: 10
    set: [*project, train.num_envs=1024, agent.policy_average_steps=50,
          schedule.decay_steps=100000, curriculum.horizon_steps=100000]
  # KAMMA 4D on the project default with three times the CAPS temporal weight, 10 seeds (job step
  # `caps4d`, at 10,000 episodes beside results/gpu-long): one seed of ten there alternates its
  # torque 0-3 N·m between steps during the approach; does a stronger smoothness term stop it?
  project-default-caps3:
    config: configs/kamma.yaml
    seeds: 10
    set: [agent.updates_per_step=64, agent.fine_inputs=10, agent.smooth_temporal=3]
  # KAMMA-IL on the project default (the tuned grid's kamma-il), with and without the actor's
  # pre-activation penalty: on the default (results/tuned) its torque tops out at ~2.5 of 3 N·m,
  # 1.18x the Controller; is the penalty what holds it there against the imitation reward's pull?
  il-default:
    config: configs/kamma-il.yaml
    set: *project
  il-no-preact:
    config: configs/kamma-il.yaml
    set: [*project, agent.actor_preact_penalty=0]
tables:
  single: [thesis, gamma-0.99, gamma-0.97, reward-x0.1, obs-norm, q-bound, preact-0.01,
           trunc-terminal, noise-per-env, handover-150k, td3, layernorm, controller]
  combined: [thesis, robust, robust-noise, default, default-gv, controller]
  ablation: [default, default-ddpg, default-no-layernorm, default-no-obs-norm, default-no-q-bound,
             default-upd64, default-batch2048, default-nstep3, controller]
  noise: [default, default-noise0.2, default-noise-per-env, controller]
  fine: [default-upd64, project-default, project-default-gv, controller]
  integral: [project-default, project-default-gv, project-default-integral,
             project-default-gv-integral, controller]
  il: [il-default, il-no-preact, controller]
  ablation-default: [project-default-ddpg, project-default-no-layernorm, project-default-no-q-bound,
                     controller]
  caps4d: [project-default-caps3, controller]
  envs1024: [project-default-1024, project-default-gv-1024, project-default-1024-handover100k,
             project-default-gv-1024-handover100k, controller]
