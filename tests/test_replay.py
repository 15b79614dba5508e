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


def _episodes(n_iter, ends, capacity):
    """Two envs stepped `n_iter` times: item j = 2 t + env has obs j, reward j + 1, next_obs
    100 + j, critic views 200 + j and 300 + j; `ends` maps j to (terminal, truncated)."""
    view = jnp.zeros(1)
    buf = replay.init(example().replace(critic_obs=view, next_critic_obs=view), allocated=capacity)
    for t in range(n_iter):
        j = jnp.array([2.0 * t, 2.0 * t + 1])
        flags = jnp.array([ends.get(int(x), (0, 0)) for x in j], jnp.float32)
        buf = replay.add(buf, replay.Transition(j[:, None], j[:, None], j + 1, 100 + j[:, None],
                                                flags[:, 0], flags[:, 1], 200 + j[:, None],
                                                300 + j[:, None]))
    return buf


def _n_step_by_start(buf):
    sample = jax.jit(replay.sample_n, static_argnums=(2, 3, 4))
    batch, steps, successor = sample(buf, jax.random.PRNGKey(0), 400, 3, 2, jnp.float32(0.5))
    out = {}
    for i, j in enumerate(np.asarray(batch.obs[:, 0]).astype(int)):
        assert float(successor[i, 0]) == 100 + j  # the start's own next_obs, for CAPS
        # The critic's views (obs + 200, next_obs + 200) follow the start and the last step.
        assert float(batch.critic_obs[i, 0]) == 200 + j
        assert float(batch.next_critic_obs[i, 0]) == float(batch.next_obs[i, 0]) + 200
        out[j] = (float(batch.reward[i]), float(batch.next_obs[i, 0]), float(batch.terminal[i]),
                  float(batch.truncated[i]), int(steps[i]))
    return out


def test_n_step_returns_follow_one_env_and_stop_at_its_episode_end():
    # env 0 is truncated at its step 1 (item 2), env 1 terminates at its step 2 (item 5);
    # 3-step returns, gamma 0.5, written out by hand: r = j + 1.
    buf = _episodes(4, {2: (0, 1), 5: (1, 0)}, capacity=8)
    assert _n_step_by_start(buf) == {
        0: (1 + 0.5 * 3, 102.0, 0.0, 1.0, 2),             # items 0, 2 (truncated): cut
        1: (2 + 0.5 * 4 + 0.25 * 6, 105.0, 1.0, 0.0, 3),  # items 1, 3, 5 (terminal last)
        2: (3.0, 102.0, 0.0, 1.0, 1),                     # item 2 ends its episode at once
        3: (4 + 0.5 * 6, 105.0, 1.0, 0.0, 2),             # items 3, 5 (terminal): cut
    }  # starts 4..7 lack two stored successors and are never drawn


def test_n_step_returns_across_the_ring_wrap():
    # 10 items in 6 slots: items 4..9 remain; only starts 4 and 5 have two stored successors,
    # and their successors 8 and 9 sit in slots 2 and 3.
    buf = _episodes(5, {5: (1, 0)}, capacity=6)
    assert _n_step_by_start(buf) == {
        4: (5 + 0.5 * 7 + 0.25 * 9, 108.0, 0.0, 0.0, 3),
        5: (6.0, 105.0, 1.0, 0.0, 1),
    }
