"""The shared off-policy core: DDPG (SPEC §5) and its robust variants, one gradient update.

Every learner of SPEC §5 uses this core; the learner rules (what is executed, what is stored)
live in `learners`. The options of the robust core are traced values in `CoreParams`, so DDPG
and TD3 agents with or without LayerNorm, reward scaling or a bounded target share one program:

- `td3`: clipped double Q (min over two target critics), target policy smoothing (clipped
  Gaussian noise on the target action) and actor / target updates every `policy_delay` critic
  updates (Fujimoto et al. 2018). Needs two critic heads.
- `layernorm`: LayerNorm before every hidden activation of the critic.
- `reward_scale`: the critic learns Q of `reward_scale * r` (Q is logged in reward units).
- `q_max`: upper bound on the Bellman target (HER clips to [-1/(1-gamma), 0]); the largest
  per-step reward over (1 - gamma) bounds every return, so a target above it is an artefact.
- `preact_penalty`: weight of the mean squared actor pre-activation in the actor loss, so a
  sigmoid output cannot stick at 0 or 1 where its gradient vanishes.
- `smooth_temporal`, `smooth_spatial`, `smooth_sigma`: CAPS (Mysore et al. 2021), the mean
  squared change of mu between a state and its stored successor, and under Gaussian noise on
  the normalised state, in the actor loss: torques that chatter cost actor loss, while what is
  executed, stored and rewarded stays the learner's rule. Squared, where CAPS uses the norm,
  whose gradient is undefined at zero change. Compiled in only where some packed agent uses it.
- `privileged_critic`: the critic (its Bellman error, target and the actor's -Q) sees the stored
  `critic_obs` (the env's noise-free observation) where the actor sees the noisy `obs`:
  asymmetric actor-critic (Pinto et al. 2018), so the value the actor climbs is that of the
  Markov state instead of a noisy view of it. Both are normalised by the actor's statistics.
  Compiled in only where the replay stores critic observations.
- `lr_final`, `lr_horizon`: both learning rates follow a cosine from 1 to `lr_final` times their
  Adam value over `lr_horizon` critic updates (optax's `cosine_decay_schedule` with alpha =
  lr_final), applied as a factor on Adam's step, so the optimiser state is Adam's own.
- `average_rate`: the shipped policy (`AgentState.shipped_params`) is an exponential moving
  average of the actor weights with this rate per training iteration, debiased as TensorFlow's
  `ExponentialMovingAverage(num_updates=...)` is: the rate is max(average_rate, 1/n) after n
  iterations with updates, so the average starts at the first trained actor, not at its random
  initialisation. 0 ships the online actor. Acting, targets and probes use the online actor.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import optax
from flax import struct

from kamma_jax import normalization
from kamma_jax.config import AgentConfig
from kamma_jax.networks import Actor, Critic
from kamma_jax.replay import Transition


@struct.dataclass
class PolicyParams:
    """What acting needs: the actor's parameters and the observation normaliser."""

    actor: dict
    obs_norm: normalization.RunningNorm


@struct.dataclass
class AgentState:
    """Online and target parameters, optimiser states, normaliser and the update count."""

    actor: dict
    critic: dict
    target_actor: dict
    target_critic: dict
    actor_opt: optax.OptState
    critic_opt: optax.OptState
    obs_norm: normalization.RunningNorm
    updates: jax.Array
    average_actor: dict

    @property
    def policy_params(self) -> PolicyParams:
        """The online actor: what acts during training."""
        return PolicyParams(self.actor, self.obs_norm)

    @property
    def shipped_params(self) -> PolicyParams:
        """The policy a run saves and evaluates: the averaged actor (the online one where
        averaging is off, `CoreParams.average_rate` 0)."""
        return PolicyParams(self.average_actor, self.obs_norm)


@struct.dataclass
class CoreParams:
    """Per-agent traced settings of the core (see the module docstring)."""

    gamma: jax.Array
    tau: jax.Array
    td3: jax.Array
    layernorm: jax.Array
    target_noise: jax.Array
    target_noise_clip: jax.Array
    policy_delay: jax.Array
    reward_scale: jax.Array
    q_max: jax.Array
    preact_penalty: jax.Array
    smooth_temporal: jax.Array
    smooth_spatial: jax.Array
    smooth_sigma: jax.Array
    action_mask: jax.Array
    lr_final: jax.Array
    lr_horizon: jax.Array
    privileged_critic: jax.Array
    average_rate: jax.Array

    @classmethod
    def from_config(cls, cfg: AgentConfig, action_mask: jax.Array, max_reward: float,
                    total_updates: int = 1) -> CoreParams:
        """`max_reward`: the largest reward a step can store (the task's bonus);
        `total_updates`: critic updates of the whole run, the learning-rate anneal's horizon
        (it matters only where cfg.lr_final < 1)."""
        f = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
        td3 = cfg.core == "td3"
        q_max = cfg.reward_scale * max(max_reward, 0.0) / (1.0 - cfg.gamma) if (
            cfg.q_bound and cfg.gamma < 1) else jnp.inf
        return cls(f(cfg.gamma), f(cfg.tau), f(td3), f(cfg.critic_layernorm),
                   f(cfg.target_noise if td3 else 0.0), f(cfg.target_noise_clip),
                   jnp.asarray(cfg.policy_delay if td3 else 1, jnp.int32), f(cfg.reward_scale),
                   f(q_max), f(cfg.actor_preact_penalty), f(cfg.smooth_temporal),
                   f(cfg.smooth_spatial), f(cfg.smooth_sigma), action_mask, f(cfg.lr_final),
                   f(max(total_updates, 1)), f(cfg.critic_privileged),
                   f(1.0 / cfg.policy_average_steps if cfg.policy_average_steps else 0.0))

    def lr_factor(self, updates: jax.Array) -> jax.Array:
        """Learning-rate multiplier after `updates` critic updates: cosine from 1 to lr_final."""
        done = jnp.minimum(updates.astype(jnp.float32) / self.lr_horizon, 1.0)
        return self.lr_final + (1.0 - self.lr_final) * 0.5 * (1.0 + jnp.cos(jnp.pi * done))


class DDPG:
    """Static pieces (modules, optimisers, critic count) of one agent configuration."""

    def __init__(self, cfg: AgentConfig, obs_dim: int, action_dim: int,
                 smoothing: bool | None = None):
        """`smoothing`: compile the CAPS terms into the actor loss (None: where cfg uses them;
        a pack passes whether any of its agents does)."""
        self.obs_dim, self.action_dim = obs_dim, action_dim
        self.fine = float(cfg.fine_inputs)
        self.smoothing = cfg.smoothing if smoothing is None else smoothing
        self.actor = Actor(tuple(cfg.hidden), action_dim)
        self.critic = Critic(tuple(cfg.hidden), cfg.critic_heads)
        self.actor_tx = optax.adam(cfg.actor_lr)
        self.critic_tx = optax.adam(cfg.critic_lr)

    def init(self, key: jax.Array) -> AgentState:
        """Fresh networks; targets start as copies; identity normaliser."""
        ka, kc = jax.random.split(key)
        obs = jnp.zeros((1, normalization.input_dim(self.obs_dim, self.fine)))
        actor = self.actor.init(ka, obs)
        critic = self.critic.init(kc, obs, jnp.zeros((1, self.action_dim)))
        return AgentState(actor, critic, actor, critic, self.actor_tx.init(actor),
                          self.critic_tx.init(critic), normalization.init(self.obs_dim),
                          jnp.zeros((), jnp.int32), actor)

    @staticmethod
    def average(agent: AgentState, hp: CoreParams, iterations: jax.Array) -> AgentState:
        """Fold the online actor into the shipped average after `iterations` (>= 1) training
        iterations with updates; before any (0) the average is the online actor."""
        n = jnp.maximum(iterations.astype(jnp.float32), 1.0)
        rate = jnp.where(hp.average_rate > 0, jnp.maximum(hp.average_rate, 1.0 / n), 1.0)
        mixed = optax.incremental_update(agent.actor, agent.average_actor, rate)
        return agent.replace(average_actor=jax.tree.map(
            lambda m, a: jnp.where(rate >= 1.0, a, m), mixed, agent.actor))

    def inputs(self, norm: normalization.RunningNorm, obs: jax.Array) -> jax.Array:
        """The networks' input of raw observations (`normalization.features`)."""
        return normalization.features(norm, obs, self.fine)

    def policy(self, params: PolicyParams, obs: jax.Array) -> jax.Array:
        """Deterministic action mu(s) in [0, 1] (all slots; the trainer masks unused ones)."""
        z = self.actor.apply(params.actor, self.inputs(params.obs_norm, obs))
        return jax.nn.sigmoid(z)

    def critic_inputs(self, norm: normalization.RunningNorm, own: jax.Array,
                      critic_obs: jax.Array | None, hp: CoreParams) -> jax.Array:
        """The critic's input: `own` (the actor's normalised input) or, for a privileged critic,
        the raw `critic_obs` normalised alike."""
        if critic_obs is None:
            return own
        return jnp.where(hp.privileged_critic > 0, self.inputs(norm, critic_obs), own)

    def q_value(self, agent: AgentState, obs: jax.Array, action: jax.Array,
                hp: CoreParams, critic_obs: jax.Array | None = None) -> jax.Array:
        """The online critic's Q(s, a) of raw observations (normalised here; `critic_obs`: the
        privileged critic's view of them): the min of the two heads with td3 (the pessimistic
        estimate TD3 bootstraps from), head 0 otherwise."""
        inputs = self.critic_inputs(agent.obs_norm, self.inputs(agent.obs_norm, obs), critic_obs,
                                    hp)
        q = self.critic.apply(agent.critic, inputs, action * hp.action_mask, hp.layernorm)
        return jnp.where(hp.td3 > 0, q.min(-1), q[..., 0])

    def _target(self, agent: AgentState, batch: Transition, next_obs: jax.Array, key: jax.Array,
                hp: CoreParams, steps: jax.Array | None = None,
                next_critic: jax.Array | None = None) -> jax.Array:
        """y = s r + gamma (1 - terminal) Q'(s', mu'(s')), TD3's min and smoothing where on;
        for n-step batches (`steps` rewards summed in r) gamma ** steps discounts Q'.
        `next_obs`: the target actor's input of s'; `next_critic`: the target critic's, where
        it differs."""
        a_next = jax.nn.sigmoid(self.actor.apply(agent.target_actor, next_obs))
        eps = jnp.clip(hp.target_noise * jax.random.normal(key, a_next.shape),
                       -hp.target_noise_clip, hp.target_noise_clip)
        a_next = jnp.clip(a_next + eps, 0.0, 1.0) * hp.action_mask
        q_next = self.critic.apply(agent.target_critic,
                                   next_obs if next_critic is None else next_critic, a_next,
                                   hp.layernorm)
        q_next = jnp.where(hp.td3 > 0, q_next.min(-1), q_next[..., 0])
        discount = hp.gamma if steps is None else hp.gamma ** steps
        y = hp.reward_scale * batch.reward + discount * (1.0 - batch.terminal) * q_next
        return jax.lax.stop_gradient(jnp.minimum(y, hp.q_max))

    def critic_loss(self, critic: dict, obs: jax.Array, batch: Transition, y: jax.Array,
                    hp: CoreParams) -> tuple[jax.Array, jax.Array]:
        """Mean squared Bellman error, summed over critic heads; also mean Q of head 0."""
        q = self.critic.apply(critic, obs, batch.action, hp.layernorm)
        return jnp.mean(jnp.sum((q - y[..., None]) ** 2, -1)), jnp.mean(q[..., 0])

    def actor_loss(self, actor: dict, critic: dict, obs: jax.Array, hp: CoreParams,
                   next_obs: jax.Array | None = None, key: jax.Array | None = None,
                   critic_obs: jax.Array | None = None) -> jax.Array:
        """-Q_0(s, mu(s)) plus the pre-activation penalty and, where compiled in (`smoothing`),
        the CAPS terms on `next_obs` and on noise drawn from `key`, averaged over the batch.
        `critic_obs`: the critic's input of s where it differs from the actor's `obs`."""
        caps = self.smoothing and next_obs is not None and key is not None
        inputs = obs
        if caps:  # one actor pass over s, its successor and its noisy neighbour
            near = obs + hp.smooth_sigma * jax.random.normal(key, obs.shape)
            inputs = jnp.concatenate([obs, next_obs, near])
        z = self.actor.apply(actor, inputs)
        mu = jax.nn.sigmoid(z)
        n = obs.shape[0]
        q = self.critic.apply(critic, obs if critic_obs is None else critic_obs,
                              mu[:n] * hp.action_mask, hp.layernorm)[..., 0]
        per_slot = lambda x: jnp.mean(jnp.sum(x * hp.action_mask, -1) / jnp.sum(hp.action_mask))  # noqa: E731
        loss = -jnp.mean(q) + hp.preact_penalty * per_slot(z[:n] ** 2)
        if caps:
            loss += (hp.smooth_temporal * per_slot((mu[:n] - mu[n:2 * n]) ** 2)
                     + hp.smooth_spatial * per_slot((mu[:n] - mu[2 * n:]) ** 2))
        return loss

    def update(self, agent: AgentState, batch: Transition, key: jax.Array, hp: CoreParams,
               steps: jax.Array | None = None, actor: bool = True,
               successor: jax.Array | None = None) -> tuple[AgentState, dict[str, jax.Array]]:
        """One critic step; every `policy_delay`-th call also one actor step (on the updated
        critic) and a soft target update. `steps`: rewards summed per item of an n-step batch;
        `successor`: its one-step next observations (default `batch.next_obs`), which the CAPS
        temporal term compares with, not the n-step successor the target bootstraps from.
        `actor=False` leaves the actor step out of the program: for calls the caller knows are
        not due for any agent (`kamma_jax.trainer.actor_period`); its actor loss is NaN."""
        obs = self.inputs(agent.obs_norm, batch.obs)
        next_obs = self.inputs(agent.obs_norm, batch.next_obs)
        c_obs = self.critic_inputs(agent.obs_norm, obs, batch.critic_obs, hp)
        c_next = self.critic_inputs(agent.obs_norm, next_obs, batch.next_critic_obs, hp)
        y = self._target(agent, batch, next_obs, key, hp, steps, c_next)
        (c_loss, q_mean), c_grad = jax.value_and_grad(self.critic_loss, has_aux=True)(
            agent.critic, c_obs, batch, y, hp)
        c_upd, critic_opt = self.critic_tx.update(c_grad, agent.critic_opt, agent.critic)
        factor = hp.lr_factor(agent.updates)
        c_upd = _scaled(c_upd, factor)
        new = agent.replace(critic=optax.apply_updates(agent.critic, c_upd), critic_opt=critic_opt,
                            updates=agent.updates + 1)
        a_loss = jnp.float32(jnp.nan)
        if actor:
            after = next_obs if successor is None else self.inputs(agent.obs_norm, successor)
            new, a_loss = self._actor_step(new, obs, after, jax.random.fold_in(key, 1), hp,
                                           agent.updates % hp.policy_delay == 0, factor, c_obs)
        return new, {"critic_loss": c_loss / hp.reward_scale**2, "actor_loss": a_loss,
                     "q_mean": q_mean / hp.reward_scale}

    def _actor_step(self, agent: AgentState, obs: jax.Array, next_obs: jax.Array,
                    key: jax.Array, hp: CoreParams, now: jax.Array, factor: jax.Array,
                    critic_obs: jax.Array | None = None) -> tuple[AgentState, jax.Array]:
        """The actor step and soft target update, kept only where `now` (the TD3 delay);
        `factor`: the learning-rate factor of this update, the one the critic step used;
        `next_obs`, `key`: the CAPS terms' successors and noise; `critic_obs`: the critic's
        input of the states, where it differs from the actor's."""
        a_loss, a_grad = jax.value_and_grad(self.actor_loss)(agent.actor, agent.critic, obs, hp,
                                                              next_obs, key, critic_obs)
        a_upd, actor_opt = self.actor_tx.update(a_grad, agent.actor_opt, agent.actor)
        actor = optax.apply_updates(agent.actor, _scaled(a_upd, factor))
        keep = lambda new, old: jax.tree.map(lambda n, o: jnp.where(now, n, o), new, old)  # noqa: E731
        actor, actor_opt = keep(actor, agent.actor), keep(actor_opt, agent.actor_opt)
        tau = jnp.where(now, hp.tau, 0.0)
        return agent.replace(
            actor=actor, actor_opt=actor_opt,
            target_actor=optax.incremental_update(actor, agent.target_actor, tau),
            target_critic=optax.incremental_update(agent.critic, agent.target_critic, tau)), a_loss


def _scaled(updates: dict, factor: jax.Array) -> dict:
    """Adam's step times the learning-rate factor (Adam's step is linear in its rate)."""
    return jax.tree.map(lambda u: u * factor, updates)
