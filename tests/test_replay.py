"""Ring replay buffer: eviction order, wrap-around, sampling only filled slots."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from kamma_jax import replay


def items(values):
    v = jnp.asarray(values, jnp.float32)
    return replay.Transition(v[:, None], v[:, None], v, v[:, None], v * 0, v * 0)


def example():
    return replay.Transition(jnp.zeros(1), jnp.zeros(1), jnp.zeros(()), jnp.zeros(1),
                             jnp.zeros(()), jnp.zeros(()))


def test_wrap_around_overwrites_oldest_first():
    buf = replay.init(example(), allocated=5)
    buf = replay.add(buf, items([0, 1, 2]))
    np.testing.assert_array_equal(buf.data.reward, [0, 1, 2, 0, 0])
    buf = replay.add(buf, items([3, 4, 5, 6]))
    # Slots 0 and 1 (items 0 and 1, the oldest) were overwritten by 5 and 6.
    np.testing.assert_array_equal(buf.data.reward, [5, 6, 2, 3, 4])
    assert int(buf.size) == 5 and int(buf.count) == 7
    buf = replay.add(buf, items([7]))
    np.testing.assert_array_equal(buf.data.reward, [5, 6, 7, 3, 4])


def test_traced_capacity_below_allocation_is_a_fifo_of_that_size():
    buf = replay.init(example(), allocated=8, capacity=3)
    buf = jax.jit(replay.add)(buf, items([1, 2, 3, 4]))
    np.testing.assert_array_equal(buf.data.reward[:3], [4, 2, 3])
    np.testing.assert_array_equal(buf.data.reward[3:], 0)
    assert int(buf.size) == 3


def test_sampling_never_returns_unfilled_slots():
    buf = replay.init(example(), allocated=100)
    buf = replay.add(buf, items([11, 12, 13]))
    batch = jax.jit(replay.sample, static_argnums=2)(buf, jax.random.PRNGKey(0), 4000)
    values = np.asarray(batch.reward)
    assert set(values.tolist()) == {11.0, 12.0, 13.0}
    # Uniform over the three filled slots: each within 5 sigma of 4000 / 3.
    counts = np.array([(values == v).sum() for v in (11, 12, 13)])
    assert np.all(np.abs(counts - 4000 / 3) < 5 * np.sqrt(4000 * (1 / 3) * (2 / 3)))


def test_terminal_and_truncation_are_stored_apart():
    buf = replay.init(example(), allocated=4)
    t = replay.Transition(jnp.zeros((2, 1)), jnp.zeros((2, 1)), jnp.zeros(2), jnp.zeros((2, 1)),
                          jnp.array([1.0, 0.0]), jnp.array([0.0, 1.0]))
    buf = replay.add(buf, t)
    np.testing.assert_array_equal(buf.data.terminal[:2], [1, 0])
    np.testing.assert_array_equal(buf.data.truncated[:2], [0, 1])
