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


def std(norm: RunningNorm) -> jax.Array:
    """The normalising std, floored at MIN_STD."""
    return jnp.maximum(jnp.sqrt(norm.var), MIN_STD)


def apply(norm: RunningNorm, obs: jax.Array) -> jax.Array:
    """(obs - mean) / std; the identity statistics of `init` leave obs unchanged."""
    return (obs - norm.mean) / std(norm)


def features(norm: RunningNorm, obs: jax.Array, fine: float = 0.0) -> jax.Array:
    """The networks' input: `apply`, and where `fine` > 0 also tanh(fine * obs / std) per
    observation, not centred, so that |obs| below std / fine (a steady-state speed error of a
    few cm/s against a std of 0.5 m/s) spans the unit range instead of a tenth of it."""
    x = apply(norm, obs)
    if fine <= 0:
        return x
    return jnp.concatenate([x, jnp.tanh(fine * obs / std(norm))], -1)


def input_dim(obs_dim: int, fine: float = 0.0) -> int:
    """Width of `features` for `obs_dim` observations."""
    return obs_dim * (2 if fine > 0 else 1)
