"""The shared DDPG core: networks, Adam, soft target updates and one gradient update."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import optax
from flax import struct

from kamma_jax.config import AgentConfig
from kamma_jax.networks import Actor, Critic
from kamma_jax.replay import Transition


@struct.dataclass
class AgentState:
    """Online and target parameters with their optimiser states."""

    actor: dict
    critic: dict
    target_actor: dict
    target_critic: dict
    actor_opt: optax.OptState
    critic_opt: optax.OptState


class DDPG:
    """Static pieces (modules, optimisers) of one agent configuration; all state is explicit."""

    def __init__(self, cfg: AgentConfig, obs_dim: int, action_dim: int):
        self.obs_dim, self.action_dim = obs_dim, action_dim
        self.actor = Actor(tuple(cfg.hidden), action_dim)
        self.critic = Critic(tuple(cfg.hidden))
        self.actor_tx = optax.adam(cfg.actor_lr)
        self.critic_tx = optax.adam(cfg.critic_lr)

    def init(self, key: jax.Array) -> AgentState:
        """Fresh networks; targets start as copies."""
        ka, kc = jax.random.split(key)
        obs = jnp.zeros((1, self.obs_dim))
        actor = self.actor.init(ka, obs)
        critic = self.critic.init(kc, obs, jnp.zeros((1, self.action_dim)))
        return AgentState(actor, critic, actor, critic, self.actor_tx.init(actor),
                          self.critic_tx.init(critic))

    def policy(self, params: dict, obs: jax.Array) -> jax.Array:
        """Deterministic action mu(s) in [0, 1]."""
        return self.actor.apply(params, obs)

    def critic_loss(self, critic: dict, agent: AgentState, batch: Transition,
                    gamma: jax.Array) -> tuple[jax.Array, jax.Array]:
        """Mean squared Bellman error to y = r + gamma (1 - terminal) Q'(s', mu'(s'))."""
        next_action = self.actor.apply(agent.target_actor, batch.next_obs)
        target_q = self.critic.apply(agent.target_critic, batch.next_obs, next_action)
        y = jax.lax.stop_gradient(batch.reward + gamma * (1.0 - batch.terminal) * target_q)
        q = self.critic.apply(critic, batch.obs, batch.action)
        return jnp.mean((q - y) ** 2), jnp.mean(q)

    def actor_loss(self, actor: dict, critic: dict, obs: jax.Array) -> jax.Array:
        """-Q(s, mu(s)) averaged over the batch."""
        return -jnp.mean(self.critic.apply(critic, obs, self.actor.apply(actor, obs)))

    def update(self, agent: AgentState, batch: Transition, gamma: jax.Array,
               tau: jax.Array) -> tuple[AgentState, dict[str, jax.Array]]:
        """One critic step, one actor step (on the updated critic), one soft target update."""
        (c_loss, q_mean), c_grad = jax.value_and_grad(self.critic_loss, has_aux=True)(
            agent.critic, agent, batch, gamma)
        c_upd, critic_opt = self.critic_tx.update(c_grad, agent.critic_opt, agent.critic)
        critic = optax.apply_updates(agent.critic, c_upd)
        a_loss, a_grad = jax.value_and_grad(self.actor_loss)(agent.actor, critic, batch.obs)
        a_upd, actor_opt = self.actor_tx.update(a_grad, agent.actor_opt, agent.actor)
        actor = optax.apply_updates(agent.actor, a_upd)
        target_actor = optax.incremental_update(actor, agent.target_actor, tau)
        target_critic = optax.incremental_update(critic, agent.target_critic, tau)
        new = AgentState(actor, critic, target_actor, target_critic, actor_opt, critic_opt)
        return new, {"critic_loss": c_loss, "actor_loss": a_loss, "q_mean": q_mean}
