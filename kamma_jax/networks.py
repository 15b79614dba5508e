"""Actor and critic MLPs of SPEC §5 (512-512-128, ELU; sigmoid actor output), with the robust
core's options: LayerNorm in the critic and several critic heads (TD3's twin Q)."""

from __future__ import annotations

from collections.abc import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp


class MLP(nn.Module):
    """ELU hidden layers (each optionally LayerNorm-ed before the activation), then a linear
    output of `out` units. `layernorm` is traced, so agents with and without it share a program."""

    hidden: Sequence[int]
    out: int

    @nn.compact
    def __call__(self, x: jax.Array, layernorm: jax.Array | bool = False) -> jax.Array:
        for width in self.hidden:
            x = nn.Dense(width)(x)
            x = jnp.where(layernorm, nn.LayerNorm()(x), x)
            x = nn.elu(x)
        return nn.Dense(self.out)(x)


class Actor(nn.Module):
    """Deterministic policy: returns the pre-activation z; the action is sigmoid(z) in [0, 1]."""

    hidden: Sequence[int]
    action_dim: int

    @nn.compact
    def __call__(self, obs: jax.Array) -> jax.Array:
        return MLP(self.hidden, self.action_dim)(obs)


class Critic(nn.Module):
    """`heads` independent Q(s, a) networks on the concatenated observation and action, their
    parameters stacked along a leading axis under `heads` and applied as one vmapped MLP (one
    batched matmul per layer: 20-32 % off an update of one to three agents on the GPU,
    benchmarks/RESULTS.md §8 "What one update costs"); returns shape (..., heads)."""

    hidden: Sequence[int]
    heads: int = 1

    @nn.compact
    def __call__(self, obs: jax.Array, action: jax.Array,
                 layernorm: jax.Array | bool = False) -> jax.Array:
        x = jnp.concatenate([obs, action], axis=-1)
        ensemble = nn.vmap(MLP, variable_axes={"params": 0}, split_rngs={"params": True},
                           in_axes=None, out_axes=-1, axis_size=self.heads)
        return ensemble(self.hidden, 1, name="heads")(x, layernorm)[..., 0, :]
