"""The training iteration as one pure function, scanned into chunks and vmapped over agents.

Agents act in a 4-slot action space: a d-dimensional learner (d = 1, 2, 4) uses the first d
slots, the rest are masked to zero everywhere (noise, replay, critic input), and a fixed linear
embedding maps the slots to the four wheels. So 1D, 2D and 4D learners have identical shapes and
share one compiled program; a masked slot gets no gradient, which makes a d-slot agent the
d-dimensional agent of the thesis up to the initial weight scale of the critic's first layer.

An *agent* is one learner with its own key, networks, optimiser states, replay buffer and batch
of environments. Everything that differs between agents without changing array shapes (learner
rule, schedule, curriculum, FIFO capacity, noise, discount, seed) is traced data in `AgentSpec`,
so many seeds and variants train in one compiled program.

With `probe.envs` > 0 (static: packed agents agree on it) every agent also steps its probe pairs
(`kamma_jax/handover.py`): the evidence of the performance-triggered schedule and curriculum.
They step in the same physics call as the agent's own envs (the 60-substep scan is
latency-bound at these batch sizes, so separate calls for the learner and Controller twins
doubled an iteration on a GPU), acting on the iteration's starting policy. Probe transitions
are never stored and draw their randomness from a key folded off the iteration's, so a
clock-driven agent trains as without probes, up to the physics' rounding at another batch size.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from typing import Any, Protocol

import jax
import jax.numpy as jnp
from flax import struct
from jax.sharding import Mesh, PartitionSpec

from kamma_jax import curricula, handover, learners, normalization, replay, schedules
from kamma_jax.config import AgentConfig, ExperimentConfig
from kamma_jax.ddpg import DDPG, AgentState, CoreParams, PolicyParams

WHEELS = ("fl", "rl", "fr", "rr")
SLOTS = 4
CPU_SAFE_BATCH = 512
"""Most envs (over all packed agents) one batched physics step takes on the CPU under jaxlib < 0.11:
larger batches of MJX's LAPACK Cholesky can hang there (docs/training.md), so the trainer steps
its envs in blocks below it."""


def cpu_lapack_may_hang() -> bool:
    """Whether this backend has jaxlib 0.10's batched-LAPACK race: a CPU under jax < 0.11."""
    return jax.default_backend() == "cpu" and jax.__version_info__ < (0, 11)


def env_block(agents: int, num_envs: int) -> int | None:
    """Envs per block of the trainer's physics step: None (all envs in one vmap) unless
    `cpu_lapack_may_hang` and `agents` x `num_envs` exceed CPU_SAFE_BATCH; then the largest
    divisor of `num_envs` that keeps `agents` x block within it (at least 1)."""
    if not cpu_lapack_may_hang() or agents * num_envs <= CPU_SAFE_BATCH:
        return None
    limit = max(1, CPU_SAFE_BATCH // agents)
    return max(b for b in range(1, min(limit, num_envs) + 1) if num_envs % b == 0)


def blocked_vmap(fn: Callable[..., Any], block: int | None) -> Callable[..., Any]:
    """`vmap(fn)` over the leading axis, or with `block` a scan over consecutive blocks of that
    many rows, each a vmap: the same computation per row, in smaller batches (which MJX's
    physics rounds differently, 1e-5 relative, as it does any other batch size)."""
    if block is None:
        return jax.vmap(fn)

    def run(*xs: Any) -> Any:
        n = jax.tree.leaves(xs)[0].shape[0]
        blocks = jax.tree.map(lambda x: x.reshape((n // block, block) + x.shape[1:]), xs)
        ys = jax.lax.map(lambda b: jax.vmap(fn)(*b), blocks)
        return jax.tree.map(lambda y: y.reshape((n,) + y.shape[2:]), ys)
    return run


def action_maps(action_dim: int) -> tuple[jax.Array, jax.Array, jax.Array]:
    """(mask over slots, slots -> wheels embedding, wheels -> slots projection) for 1/2/4D.

    1D drives all wheels with slot 0, 2D drives the left pair with slot 0 and the right pair
    with slot 1; projection takes the mean of the wheels a slot drives.
    """
    drives = {1: [[0, 1, 2, 3]], 2: [[0, 1], [2, 3]], 4: [[0], [1], [2], [3]]}[action_dim]
    embed = jnp.zeros((SLOTS, 4))
    project = jnp.zeros((4, SLOTS))
    for slot, wheels in enumerate(drives):
        embed = embed.at[slot, jnp.array(wheels)].set(1.0)
        project = project.at[jnp.array(wheels), slot].set(1.0 / len(wheels))
    mask = (jnp.arange(SLOTS) < action_dim).astype(jnp.float32)
    return mask, embed, project


class TrackingEnv(Protocol):
    """What the trainer needs of an environment (the brax `Env` API plus two methods).

    Actions are the four wheels' brax actions in [-1, 1]; `expert_action` returns the same.
    A privileged critic (`agent.critic_privileged`) also reads `state.info["privileged_obs"]`,
    the observation without sensor noise.
    """

    observation_size: int
    action_size: int

    def reset_to(self, rng: jax.Array, command: jax.Array) -> Any: ...
    def step(self, state: Any, action: jax.Array) -> Any: ...
    def expert_action(self, obs: jax.Array) -> jax.Array: ...


@struct.dataclass
class AgentSpec:
    """Per-agent settings that are traced values, not compile-time constants."""

    rule: learners.Rule
    schedule: schedules.Schedule
    curriculum: curricula.Curriculum
    core: CoreParams
    omega_cmd: jax.Array
    action_mask: jax.Array
    embed: jax.Array
    project: jax.Array
    capacity: jax.Array
    noise_std: jax.Array
    noise_std_max: jax.Array
    obs_norm: jax.Array
    bootstrap_truncation: jax.Array
    probe_window: jax.Array
    seed: jax.Array

    @classmethod
    def from_config(cls, cfg: ExperimentConfig, seed: int) -> AgentSpec:
        f = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
        a = cfg.agent
        mask, embed, project = action_maps(cfg.task.action_dim)
        return cls(learners.Rule.from_algo(a.algo, a.guide_norm, a.expert_q_filter),
                   schedules.Schedule.from_config(cfg.schedule),
                   curricula.Curriculum.from_config(cfg.curriculum),
                   CoreParams.from_config(a, mask, cfg.task.bonus,
                                          cfg.total_iterations * a.updates_per_step),
                   f(cfg.task.omega_cmd),
                   mask, embed, project, jnp.asarray(a.replay_capacity, jnp.int32),
                   f(a.noise_std), f(max(a.noise_std, a.noise_std_max)), f(a.obs_norm),
                   f(a.bootstrap_truncation), jnp.asarray(cfg.probe.window, jnp.int32),
                   jnp.asarray(seed, jnp.uint32))


@struct.dataclass
class TrainState:
    """Everything a run needs to continue exactly: networks, replay, envs, keys, counters,
    the triggers' state and the probe pairs."""

    agent: AgentState
    replay: replay.Replay
    env_state: Any
    key: jax.Array
    env_steps: jax.Array
    episodes: jax.Array
    iteration: jax.Array
    ep_true: jax.Array
    ep_shaped: jax.Array
    env_noise: jax.Array
    adaptive: handover.Adaptive


def stack_specs(specs: list[AgentSpec]) -> AgentSpec:
    """Stack per-agent specs along a leading agent axis."""
    return jax.tree.map(lambda *xs: jnp.stack(xs), *specs)


def agent_map(fn: Callable[..., Any], mesh: Mesh | None) -> Callable[..., Any]:
    """`vmap(fn)` over the leading agent axis of every argument; over a mesh of devices each
    device runs its own agents as a program of their own (shard_map), so nothing communicates:
    a plain jit over sharded agents would all-reduce the physics solver's batched loop condition
    across devices on every solver iteration (the results are the same, the waiting is not)."""
    batched = jax.vmap(fn)
    if mesh is None:
        return batched
    agents = PartitionSpec("agents")
    # check_vma off: mjx's solver returns an axis-invariant constant from one branch of a cond
    return jax.shard_map(batched, mesh=mesh, in_specs=agents, out_specs=agents, check_vma=False)


def _concat_rows(trees: tuple[Any, ...]) -> Any:
    """The trees' leaves joined along the leading (env) axis."""
    return jax.tree.map(lambda *xs: jnp.concatenate(xs), *trees)


def _split_rows(tree: Any, sizes: tuple[int, int]) -> tuple[Any, Any, Any]:
    """`tree` cut along the leading axis into its first sizes[0] rows, the next sizes[1], and
    the rest (the inverse of `_concat_rows` for the agent's envs and its two probe twins)."""
    a, b = sizes
    return (jax.tree.map(lambda x: x[:a], tree), jax.tree.map(lambda x: x[a:a + b], tree),
            jax.tree.map(lambda x: x[a + b:], tree))


def _select_rows(done: jax.Array, fresh: Any, old: Any) -> Any:
    """Per env, the fresh value where `done`, else the old one."""
    def pick(f, o):
        return jnp.where(done.reshape(done.shape + (1,) * (o.ndim - 1)), f, o)
    return jax.tree.map(pick, fresh, old)


def actor_period(agents: Iterable[AgentConfig]) -> int:
    """The largest number of updates dividing every agent's actor-step period (TD3: its delay;
    DDPG: 1), which `Trainer` compiles the actor step around."""
    return math.gcd(*(a.policy_delay if a.core == "td3" else 1 for a in agents))


class Trainer:
    """Builds the jitted `init` and `run_chunk` for one shape-defining configuration.

    Agents packed together must share: env parameters, network sizes, batch size, updates per
    step, env count, probe pairs and the allocated replay size (`allocated`, at least every
    agent's capacity).
    """

    def __init__(self, env: TrackingEnv, cfg: ExperimentConfig, allocated: int | None = None,
                 actor_period: int = 1, smoothing: bool | None = None,
                 privileged: bool | None = None):
        """`actor_period`: a number that divides every packed agent's TD3 delay (1 for DDPG;
        `actor_period(configs)`); the actor step is compiled only into the updates it can be due
        at, instead of computed at every update and discarded where not due. `smoothing`,
        `privileged`: whether any packed agent uses the CAPS terms, a privileged critic (None:
        cfg's own agent decides); the replay stores the critic's view only for the latter."""
        self.env, self.cfg = env, cfg
        self.num_envs = cfg.train.num_envs
        self.probe_pairs = cfg.probe.envs
        self.episode_steps = cfg.robot.episode_steps
        if env.action_size != 4:
            raise ValueError(f"the trainer drives all four wheels; the env takes "
                             f"{env.action_size} action dimensions (build it with action_dim=4)")
        self.ddpg = DDPG(cfg.agent, env.observation_size, SLOTS, smoothing)
        self.privileged = cfg.agent.critic_privileged if privileged is None else privileged
        self.allocated = allocated or cfg.agent.replay_capacity
        self.batch_size = cfg.agent.batch_size
        self.updates = cfg.agent.updates_per_step
        self.n_step = cfg.agent.n_step
        self.actor_period = math.gcd(actor_period, self.updates)
        # n-step starts need their n - 1 successors stored (replay.sample_n)
        self.learning_starts = max(cfg.agent.learning_starts, cfg.agent.batch_size,
                                   (self.n_step - 1) * self.num_envs + 1)
        self.init = jax.jit(jax.vmap(self._init))
        self.run_chunk = self._chunk_jit(None)

    def chunk_program(self, mesh: Mesh | None) -> Callable[..., Any]:
        """`run_chunk`, or for agents sharded over `mesh` the same chunk run per device."""
        return self.run_chunk if mesh is None else self._chunk_jit(mesh)

    def _chunk_jit(self, mesh: Mesh | None) -> Callable[..., Any]:
        """The jitted chunk over all agents (state donated; chunk length static)."""
        def chunk(ts: TrainState, spec: AgentSpec, length: int) -> tuple[TrainState, dict]:
            agents = jax.tree.leaves(spec)[0].shape[0]
            return agent_map(lambda t, s: self._chunk(t, s, length, agents), mesh)(ts, spec)
        return jax.jit(chunk, static_argnums=2, donate_argnums=0)

    def deterministic_action(self, params: PolicyParams, spec: AgentSpec,
                             obs: jax.Array) -> jax.Array:
        """The env's brax action of the noise-free policy (evaluation)."""
        u = self.ddpg.policy(params, obs) * spec.action_mask
        return 2.0 * (u @ spec.embed) - 1.0

    def _draw_noise(self, spec: AgentSpec, key: jax.Array) -> jax.Array:
        """Per-env exploration std, uniform in [noise_std, noise_std_max]."""
        return jax.random.uniform(key, (self.num_envs,), minval=spec.noise_std,
                                  maxval=spec.noise_std_max)

    def _reset_envs(self, spec: AgentSpec, key: jax.Array, step: jax.Array,
                    level: jax.Array, n: int) -> Any:
        """n envs from rest with commands from the curriculum at `step` / `level`."""
        k_cmd, k_env = jax.random.split(key)
        speeds = curricula.sample_speeds(spec.curriculum, k_cmd, step, n, level)
        commands = jnp.stack([speeds, jnp.full_like(speeds, spec.omega_cmd)], axis=-1)
        return jax.vmap(self.env.reset_to)(jax.random.split(k_env, n), commands)

    def _init_probes(self, spec: AgentSpec, key: jax.Array) -> handover.Probes | None:
        """Probe pairs (learner and Controller twins from the same reset), staggered starts."""
        if not self.probe_pairs:
            return None
        envs = self._reset_envs(spec, key, jnp.zeros((), jnp.int32), jnp.zeros(()),
                                self.probe_pairs)
        zeros = jnp.zeros(self.probe_pairs)
        return handover.Probes(envs, envs, handover.start_offsets(
            self.probe_pairs, self.episode_steps), zeros, zeros)

    def _probe_actions(self, spec: AgentSpec, policy: PolicyParams,
                       probes: handover.Probes) -> tuple[jax.Array, jax.Array]:
        """The brax actions of the learner twins (noise-free policy) and the Controller twins."""
        return (self.deterministic_action(policy, spec, probes.learner.obs),
                jax.vmap(self.env.expert_action)(probes.controller.obs))

    def _decide_probes(self, spec: AgentSpec, adaptive: handover.Adaptive, learner: Any,
                       controller: Any, key: jax.Array,
                       step: jax.Array) -> tuple[handover.Adaptive, dict]:
        """Fold the stepped probe pairs into their episodes, reset those due, and let the
        triggers decide."""
        finished, mean_l, mean_c, restart, probes = handover.probe_episodes(
            adaptive.probes, learner.metrics["abs_e_v"], controller.metrics["abs_e_v"],
            learner.done, controller.done)
        fresh = self._reset_envs(spec, key, step, adaptive.level, self.probe_pairs)
        probes = probes.replace(learner=_select_rows(restart, fresh, learner),
                                controller=_select_rows(restart, fresh, controller))
        adaptive, decided = handover.decide(adaptive.replace(probes=probes), spec.schedule,
                                            spec.curriculum, spec.probe_window, step, finished,
                                            mean_l, mean_c)
        metrics = {"probe_episodes_finished": finished.sum(),
                   "probe_error_learner_sum": jnp.sum(jnp.where(finished, mean_l, 0.0)),
                   "probe_error_controller_sum": jnp.sum(jnp.where(finished, mean_c, 0.0)),
                   "probe_decisions": decided}
        return adaptive, metrics

    def _init(self, spec: AgentSpec) -> TrainState:
        key = jax.random.PRNGKey(spec.seed)
        key, k_agent, k_env, k_noise = jax.random.split(key, 4)
        env_state = self._reset_envs(spec, k_env, jnp.zeros((), jnp.int32), jnp.zeros(()),
                                     self.num_envs)
        obs_dim, act_dim = self.env.observation_size, SLOTS
        view = jnp.zeros(obs_dim) if self.privileged else None
        example = replay.Transition(jnp.zeros(obs_dim), jnp.zeros(act_dim), jnp.zeros(()),
                                    jnp.zeros(obs_dim), jnp.zeros(()), jnp.zeros(()), view, view)
        buffer = replay.init(example, self.allocated, spec.capacity)
        zeros = jnp.zeros(self.num_envs)
        i0 = jnp.zeros((), jnp.int32)
        probes = self._init_probes(spec, jax.random.fold_in(key, 1))
        return TrainState(self.ddpg.init(k_agent), buffer, env_state, key, i0, i0, i0, zeros,
                          zeros, self._draw_noise(spec, k_noise),
                          handover.init(spec.schedule, probes))

    def _critic_view(self, env_state: Any) -> jax.Array | None:
        """The privileged critic's observation of the envs, or None where no agent has one."""
        return env_state.info["privileged_obs"] if self.privileged else None

    def _step_envs(self, agents: int, state: Any, action: jax.Array) -> Any:
        """`env.step` over the leading env axis, in blocks where `agents` packed agents' envs
        would make too large a batch for this backend (`env_block`)."""
        return blocked_vmap(self.env.step, env_block(agents, action.shape[0]))(state, action)

    def _iteration(self, spec: AgentSpec, ts: TrainState,
                   agents: int = 1) -> tuple[TrainState, dict]:
        """Step every env once by the learner's rule, store, update, reset finished episodes
        (`agents`: how many are packed, for `_step_envs`)."""
        key, k_noise, k_mask, k_reset, k_upd, k_sigma = jax.random.split(ts.key, 6)
        p = schedules.current(spec.schedule, ts.env_steps, ts.adaptive.p)
        obs = ts.env_state.obs
        seen = self._critic_view(ts.env_state)
        norm = jax.tree.map(lambda n, o: jnp.where(spec.obs_norm > 0, n, o),
                            normalization.update(ts.agent.obs_norm, obs), ts.agent.obs_norm)
        agent0 = ts.agent.replace(obs_norm=norm)
        mu = self.ddpg.policy(agent0.policy_params, obs)
        noisy = mu + ts.env_noise[:, None] * jax.random.normal(k_noise, mu.shape)
        u_agent = jnp.clip(noisy, 0.0, 1.0) * spec.action_mask
        u_expert = 0.5 * (jax.vmap(self.env.expert_action)(obs) + 1.0) @ spec.project
        # KAMMA-Q: the critic's verdict, expert against the noise-free learner (once trained).
        q_expert = self.ddpg.q_value(agent0, obs, u_expert, spec.core, seen)
        q_learner = self.ddpg.q_value(agent0, obs, mu, spec.core, seen)
        preferred = (q_expert > q_learner) | (ts.replay.size < self.learning_starts)
        u, expert_acts = learners.act(spec.rule, k_mask, p, u_agent, u_expert, preferred)
        action = 2.0 * (u @ spec.embed) - 1.0
        if self.probe_pairs:
            probes = ts.adaptive.probes
            states = (ts.env_state, probes.learner, probes.controller)
            actions = (action, *self._probe_actions(spec, agent0.policy_params, probes))
            nxt, probe_l, probe_c = _split_rows(
                self._step_envs(agents, _concat_rows(states), jnp.concatenate(actions)),
                (self.num_envs, self.probe_pairs))
        else:
            nxt = self._step_envs(agents, ts.env_state, action)
        r_env = nxt.reward
        # The noise-free policy's own chatter on training states (see `policy_change` below).
        change = (self.ddpg.policy(agent0.policy_params, nxt.obs) - mu) * spec.action_mask
        policy_change = jnp.sum((change @ spec.embed) ** 2, -1).mean()
        r = learners.stored_reward(spec.rule, p, r_env, u, u_agent, u_expert)
        truncated = nxt.info["truncation"]
        terminal = nxt.done * (1.0 - truncated * spec.bootstrap_truncation)
        buffer = replay.add(ts.replay, replay.Transition(obs, u, r, nxt.obs, terminal, truncated,
                                                         seen, self._critic_view(nxt)))

        def update(agent, k, actor):
            k_batch, k_target = jax.random.split(k)
            if self.n_step == 1:
                return self.ddpg.update(agent, replay.sample(buffer, k_batch, self.batch_size),
                                        k_target, spec.core, actor=actor)
            batch, steps, successor = replay.sample_n(buffer, k_batch, self.batch_size,
                                                      self.n_step, self.num_envs, spec.core.gamma)
            return self.ddpg.update(agent, batch, k_target, spec.core, steps, actor=actor,
                                    successor=successor)

        def group(agent, ks):
            """`actor_period` updates; only the first can be due an actor step (see __init__)."""
            ms = []
            for j in range(self.actor_period):
                agent, m = update(agent, ks[j], j == 0)
                ms.append(m)
            return agent, {**ms[-1], "actor_loss": ms[0]["actor_loss"]}

        keys = jax.random.split(k_upd, self.updates)
        keys = keys.reshape((self.updates // self.actor_period, self.actor_period) + keys.shape[1:])
        agent, losses = jax.lax.scan(group, agent0, keys)
        ready = buffer.size >= self.learning_starts
        agent = jax.tree.map(lambda n, o: jnp.where(ready, n, o), agent, agent0)
        agent = self.ddpg.average(agent, spec.core, agent.updates // self.updates)
        losses = jax.tree.map(lambda x: jnp.where(ready, x[-1], jnp.nan), losses)

        done = nxt.done > 0
        ep_true, ep_shaped = ts.ep_true + r_env, ts.ep_shaped + r
        env_steps = ts.env_steps + self.num_envs
        adaptive, probe_metrics = ts.adaptive, {}
        if self.probe_pairs:
            adaptive, probe_metrics = self._decide_probes(
                spec, adaptive, probe_l, probe_c, jax.random.fold_in(ts.key, 1), env_steps)
        cur_state = curricula.state(spec.curriculum, ts.env_steps, ts.adaptive.level)
        adaptive = handover.track(adaptive, p, schedules.floor(spec.schedule),
                                  cur_state["curriculum_progress"], ts.episodes)
        fresh = self._reset_envs(spec, k_reset, env_steps, adaptive.level, self.num_envs)
        torques = nxt.info["torques"].mean(0)
        metrics = {
            "reward_true": r_env.mean(), "reward_shaped": r.mean(), "expert_weight": p,
            "expert_acted": expert_acts.mean(), "expert_q_preferred": preferred.mean(),
            "abs_speed_error": nxt.metrics["abs_e_v"].mean(), "policy_change": policy_change,
            "episode_return_true_sum": jnp.sum(jnp.where(done, ep_true, 0.0)),
            "episode_return_shaped_sum": jnp.sum(jnp.where(done, ep_shaped, 0.0)),
            "episodes_finished": done.sum(), "ready": ready,
            **{f"torque_{w}": torques[i] for i, w in enumerate(WHEELS)},
            **losses, **cur_state, **probe_metrics,
        }
        env_noise = jnp.where(done, self._draw_noise(spec, k_sigma), ts.env_noise)
        new = TrainState(agent, buffer, _select_rows(done, fresh, nxt), key, env_steps,
                         ts.episodes + done.sum(), ts.iteration + 1,
                         jnp.where(done, 0.0, ep_true), jnp.where(done, 0.0, ep_shaped),
                         env_noise, adaptive)
        return new, metrics

    def _chunk(self, ts: TrainState, spec: AgentSpec, length: int,
               agents: int) -> tuple[TrainState, dict]:
        """`length` iterations; returns chunk summaries and where things first went non-finite."""
        def body(carry, _):
            ts, first_bad = carry
            ts, m = self._iteration(spec, ts, agents)
            finite = jnp.isfinite(jnp.stack([jnp.where(m["ready"], m[k], 0.0) for k in
                                             ("critic_loss", "actor_loss", "q_mean")]))
            first_bad = jnp.where((first_bad < 0) & ~finite, ts.iteration, first_bad)
            return (ts, first_bad), m

        start = jnp.full((3,), -1, jnp.int32)
        (ts, first_bad), m = jax.lax.scan(body, (ts, start), None, length=length)
        sums = ("episode_return_true_sum", "episode_return_shaped_sum", "episodes_finished",
                "probe_episodes_finished", "probe_error_learner_sum", "probe_error_controller_sum",
                "probe_decisions")
        ready = m["ready"]
        summary = {}
        for k, v in m.items():
            if k in sums:
                summary[k] = v.sum()
            elif k in ("critic_loss", "actor_loss", "q_mean"):
                summary[k] = jnp.sum(jnp.where(ready, v, 0.0)) / jnp.maximum(ready.sum(), 1)
            elif k != "ready":
                summary[k] = v.mean()
        summary["updates_done"] = ready.sum() * self.updates
        if self.probe_pairs:
            n = summary["probe_episodes_finished"]
            for who in ("learner", "controller"):
                summary[f"probe_error_{who}"] = jnp.where(
                    n > 0, summary[f"probe_error_{who}_sum"] / jnp.maximum(n, 1), jnp.nan)
        summary["expert_weight_end"] = m["expert_weight"][-1]
        summary["handover_episode"] = ts.adaptive.handover_episode
        summary["curriculum_full_episode"] = ts.adaptive.curriculum_full_episode
        params_finite = jnp.all(jnp.stack([jnp.all(jnp.isfinite(x)) for x in
                                           jax.tree.leaves((ts.agent.actor, ts.agent.critic))]))
        summary["first_nonfinite"] = first_bad
        summary["params_finite"] = params_finite
        summary["env_steps"] = ts.env_steps
        summary["episodes"] = ts.episodes
        summary["iteration"] = ts.iteration
        return ts, summary
