"""Actor and critic MLPs of SPEC §5 (512-512-128, ELU; sigmoid actor output)."""

from __future__ import annotations

from collections.abc import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp


class MLP(nn.Module):
    """ELU hidden layers then a linear output of `out` units."""

    hidden: Sequence[int]
    out: int

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        for width in self.hidden:
            x = nn.elu(nn.Dense(width)(x))
        return nn.Dense(self.out)(x)


class Actor(nn.Module):
    """Deterministic policy mu(s) in [0, 1]^action_dim (actor-output units)."""

    hidden: Sequence[int]
    action_dim: int

    @nn.compact
    def __call__(self, obs: jax.Array) -> jax.Array:
        return nn.sigmoid(MLP(self.hidden, self.action_dim)(obs))


class Critic(nn.Module):
    """Q(s, a) from the concatenated observation and action."""

    hidden: Sequence[int]

    @nn.compact
    def __call__(self, obs: jax.Array, action: jax.Array) -> jax.Array:
        return MLP(self.hidden, 1)(jnp.concatenate([obs, action], axis=-1))[..., 0]
