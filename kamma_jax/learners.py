"""Learner rules (SPEC §5 table): which action is executed and which reward is stored.

A rule is data, not code, so DDPG, KA-DDPG, KAMMA and KAMMA-IL agents can be vmapped side by
side in one compiled program. All actions here are in actor-output units [0, 1].
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from kamma_jax.config import ALGOS


@struct.dataclass
class Rule:
    """blend: KA-DDPG mixing; mask: KAMMA Bernoulli expert; guide_applied: the guiding reward
    compares the applied action (KAMMA) rather than the agent's own (KA-DDPG); guide_mode:
    0 env reward only, 1 scheduled mix, 2 guiding reward only (IL); squared: Alg. 1's ||.||^2;
    q_filter: KAMMA-Q, the masked expert acts only where the critic prefers its action."""

    blend: jax.Array
    mask: jax.Array
    guide_applied: jax.Array
    guide_mode: jax.Array
    squared: jax.Array
    q_filter: jax.Array

    @classmethod
    def from_algo(cls, algo: str, guide_norm: str = "norm", q_filter: bool = False) -> Rule:
        if algo not in ALGOS:
            raise ValueError(f"unknown learner {algo!r}; allowed: {', '.join(ALGOS)}")
        blend, mask, applied, mode = {
            "ddpg": (0, 0, 0, 0), "ka-ddpg": (1, 0, 0, 1),
            "kamma": (0, 1, 1, 1), "kamma-il": (0, 1, 1, 2)}[algo]
        f = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
        return cls(f(blend), f(mask), f(applied), jnp.asarray(mode, jnp.int32),
                   jnp.asarray(guide_norm == "squared"), jnp.asarray(q_filter))


def act(rule: Rule, key: jax.Array, p: jax.Array, u_agent: jax.Array, u_expert: jax.Array,
        expert_preferred: jax.Array | bool = True) -> tuple[jax.Array, jax.Array]:
    """Executed action per env and the per-env flag 'the expert acted' (KAMMA's mask).

    KA-DDPG: p u_exp + (1 - p) u_agent. KAMMA: u_exp with probability p, drawn per env; with
    the Q-filter only where `expert_preferred` (the critic's verdict per env) also holds.
    """
    drawn = jax.random.bernoulli(key, p * rule.mask, u_agent.shape[:-1])
    expert_acts = drawn & (expert_preferred | ~rule.q_filter)
    alpha = p * rule.blend
    blended = alpha * u_expert + (1.0 - alpha) * u_agent
    return jnp.where(expert_acts[..., None], u_expert, blended), expert_acts


def stored_reward(rule: Rule, p: jax.Array, r_env: jax.Array, u_applied: jax.Array,
                  u_agent: jax.Array, u_expert: jax.Array) -> jax.Array:
    """The reward written to the replay: r_env, p r_guide + (1 - p) r_env, or r_guide alone."""
    compared = jnp.where(rule.guide_applied > 0, u_applied, u_agent)
    sq = jnp.sum((compared - u_expert) ** 2, axis=-1)
    r_guide = -jnp.where(rule.squared, sq, jnp.sqrt(sq))
    w_guide = jnp.select([rule.guide_mode == 0, rule.guide_mode == 1], [0.0, p], 1.0)
    return w_guide * r_guide + (1.0 - w_guide) * r_env
