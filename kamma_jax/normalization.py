"""Running observation normalisation kept in the training state (and so in checkpoints)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

MIN_STD = 1e-3
"""Floor on the normalising std, so a constant input (omega_cmd = 0) is not blown up."""


@struct.dataclass
class RunningNorm:
    """Mean and variance of every observation seen so far (Chan et al. parallel update)."""

    mean: jax.Array
    var: jax.Array
    count: jax.Array


def init(dim: int) -> RunningNorm:
    """Identity statistics: mean 0, variance 1, nothing counted."""
    return RunningNorm(jnp.zeros(dim), jnp.ones(dim), jnp.zeros(()))


def update(norm: RunningNorm, batch: jax.Array) -> RunningNorm:
    """Fold a (n, dim) batch into the running statistics."""
    n = batch.shape[0]
    b_mean, b_var = batch.mean(0), batch.var(0)
    total = norm.count + n
    delta = b_mean - norm.mean
    mean = norm.mean + delta * n / total
    m2 = norm.var * norm.count + b_var * n + delta**2 * norm.count * n / total
    return RunningNorm(mean, m2 / total, total)


def apply(norm: RunningNorm, obs: jax.Array) -> jax.Array:
    """(obs - mean) / std; the identity statistics of `init` leave obs unchanged."""
    return (obs - norm.mean) / jnp.maximum(jnp.sqrt(norm.var), MIN_STD)
