"""Device-resident ring replay buffer as pure init / add / sample functions.

The array has a fixed allocated size; `capacity` (<= allocated) is a traced value, so agents with
a 10k FIFO and a 1M buffer can share one compiled program. Writes go to slots
(count + i) mod capacity, so the oldest items are overwritten first. The trainer adds one
transition per env per iteration in env order, so an env's next step lies `num_envs` slots on:
`sample_n` follows that stride to build n-step returns.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class Transition:
    """One stored step; `terminal` stops bootstrapping, `truncated` is kept for the record.
    `critic_obs`, `next_critic_obs`: what an asymmetric critic sees of the two states (the env's
    noise-free observation); None stores nothing, and the critic sees `obs`, `next_obs`."""

    obs: jax.Array
    action: jax.Array
    reward: jax.Array
    next_obs: jax.Array
    terminal: jax.Array
    truncated: jax.Array
    critic_obs: jax.Array | None = None
    next_critic_obs: jax.Array | None = None


@struct.dataclass
class Replay:
    """Ring buffer state: the items, how many were ever added, and the usable capacity."""

    data: Transition
    count: jax.Array
    capacity: jax.Array

    @property
    def size(self) -> jax.Array:
        """Number of filled slots."""
        return jnp.minimum(self.count, self.capacity)


def init(example: Transition, allocated: int, capacity: int | jax.Array | None = None) -> Replay:
    """Empty buffer of `allocated` slots shaped like one `example` transition."""
    data = jax.tree.map(lambda x: jnp.zeros((allocated, *jnp.shape(x)), jnp.asarray(x).dtype),
                        example)
    cap = allocated if capacity is None else capacity
    return Replay(data, jnp.zeros((), jnp.int32), jnp.asarray(cap, jnp.int32))


def add(replay: Replay, batch: Transition) -> Replay:
    """Append a leading-axis batch of transitions, overwriting the oldest when full."""
    n = jax.tree.leaves(batch)[0].shape[0]
    slots = (replay.count + jnp.arange(n, dtype=jnp.int32)) % replay.capacity
    data = jax.tree.map(lambda buf, x: buf.at[slots].set(x), replay.data, batch)
    return replay.replace(data=data, count=replay.count + n)


def sample(replay: Replay, key: jax.Array, batch_size: int) -> Transition:
    """Uniform sample with replacement over the filled slots only."""
    idx = jax.random.randint(key, (batch_size,), 0, jnp.maximum(replay.size, 1))
    return jax.tree.map(lambda buf: buf[idx], replay.data)


def sample_n(replay: Replay, key: jax.Array, batch_size: int, n: int, stride: int,
             gamma: jax.Array) -> tuple[Transition, jax.Array, jax.Array]:
    """Uniform sample of n-step transitions: reward the discounted sum of up to n stored rewards
    of one env (`stride` slots apart), cut after the first step that ends its episode; next_obs,
    terminal and truncated those of the last step summed. Also returns that step count, so the
    target bootstraps with gamma ** steps, and the start's one-step next_obs (the successor of
    the actor's temporal smoothness term). Only starts whose n - 1 successors are stored are
    drawn (needs more than (n - 1) x stride items)."""
    lag = (n - 1) * stride
    start = replay.count - replay.size + jax.random.randint(
        key, (batch_size,), 0, jnp.maximum(replay.size - lag, 1))
    slots = (start[:, None] + stride * jnp.arange(n, dtype=jnp.int32)) % replay.capacity
    seq = jax.tree.map(lambda buf: buf[slots], replay.data)
    ended = jnp.maximum(seq.terminal, seq.truncated) > 0
    alive = jnp.cumprod(jnp.concatenate(
        [jnp.ones((batch_size, 1)), 1.0 - ended[:, :-1]], axis=1), axis=1)
    ret = jnp.sum(alive * gamma ** jnp.arange(n) * seq.reward, axis=1)
    last = jnp.sum(alive, axis=1).astype(jnp.int32) - 1
    rows = jnp.arange(batch_size)
    first = lambda x: None if x is None else x[:, 0]  # noqa: E731
    final = lambda x: None if x is None else x[rows, last]  # noqa: E731
    out = Transition(first(seq.obs), first(seq.action), ret, final(seq.next_obs),
                     final(seq.terminal), final(seq.truncated), first(seq.critic_obs),
                     final(seq.next_critic_obs))
    return out, last + 1, seq.next_obs[:, 0]
