"""Learner rules and the DDPG core on hand-built inputs (SPEC §5)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from kamma_jax import replay
from kamma_jax.config import AgentConfig
from kamma_jax.ddpg import DDPG
from kamma_jax.learners import Rule, act, stored_reward
from kamma_jax.trainer import action_maps

U_AGENT = jnp.array([[0.5, 0.5, 0.5, 0.5]])
U_EXP = jnp.array([[0.8, 0.8, 0.2, 0.2]])
P = jnp.float32(0.25)
R_ENV = jnp.array([-2.0])


@pytest.mark.parametrize("p", [0.0, 0.3, 1.0])
def test_kamma_mask_frequency_is_expert_probability(p):
    n = 10000
    u, expert = act(Rule.from_algo("kamma"), jax.random.PRNGKey(0), jnp.float32(p),
                    jnp.zeros((n, 4)), jnp.ones((n, 4)))
    freq = float(expert.mean())
    assert abs(freq - p) <= 4 * np.sqrt(p * (1 - p) / n)
    if p in (0.0, 1.0):
        assert freq == p
    # The applied action is the expert's exactly where the mask says the expert acted.
    np.testing.assert_array_equal(np.asarray(u[:, 0]), np.asarray(expert, np.float32))


def test_ka_ddpg_blends_and_ddpg_ignores_the_expert():
    u, expert = act(Rule.from_algo("ka-ddpg"), jax.random.PRNGKey(0), P, U_AGENT, U_EXP)
    np.testing.assert_allclose(u, [[0.575, 0.575, 0.425, 0.425]], rtol=1e-6)
    assert not bool(expert.any())
    u, _ = act(Rule.from_algo("ddpg"), jax.random.PRNGKey(0), P, U_AGENT, U_EXP)
    np.testing.assert_allclose(u, U_AGENT)


# ||u_agent - u_exp|| = sqrt(4 * 0.09) = 0.6
@pytest.mark.parametrize("algo, applied, expected", [
    ("ddpg", U_AGENT, -2.0),
    ("ka-ddpg", 0.25 * U_EXP + 0.75 * U_AGENT, 0.25 * -0.6 + 0.75 * -2.0),
    ("kamma", U_AGENT, 0.25 * -0.6 + 0.75 * -2.0),
    ("kamma", U_EXP, 0.75 * -2.0),
    ("kamma-il", U_AGENT, -0.6),
    ("kamma-il", U_EXP, 0.0),
])
def test_stored_reward_per_learner(algo, applied, expected):
    r = stored_reward(Rule.from_algo(algo), P, R_ENV, applied, U_AGENT, U_EXP)
    np.testing.assert_allclose(r, [expected], rtol=1e-5, atol=1e-7)


def test_squared_guide_norm_and_il_independence_of_env_reward():
    r = stored_reward(Rule.from_algo("kamma", "squared"), P, R_ENV, U_AGENT, U_AGENT, U_EXP)
    np.testing.assert_allclose(r, [0.25 * -0.36 + 0.75 * -2.0], rtol=1e-5)
    rule = Rule.from_algo("kamma-il")
    for r_env in (-100.0, 0.0, 5.0):
        r = stored_reward(rule, P, jnp.array([r_env]), U_AGENT, U_AGENT, U_EXP)
        np.testing.assert_allclose(r, [-0.6], rtol=1e-5)


def test_unknown_algo_is_refused():
    with pytest.raises(ValueError, match="unknown learner 'sac'"):
        Rule.from_algo("sac")


def test_action_maps_embed_and_project():
    mask, embed, project = action_maps(2)
    np.testing.assert_array_equal(mask, [1, 1, 0, 0])
    np.testing.assert_allclose(jnp.array([0.2, 0.9, 0, 0]) @ embed, [0.2, 0.2, 0.9, 0.9], rtol=1e-6)
    np.testing.assert_allclose(jnp.array([0.1, 0.3, 0.6, 1.0]) @ project, [0.2, 0.8, 0, 0])
    mask, embed, project = action_maps(1)
    np.testing.assert_allclose(jnp.array([0.7, 0, 0, 0]) @ embed, [0.7] * 4, rtol=1e-6)
    np.testing.assert_allclose(jnp.array([0.1, 0.3, 0.6, 1.0]) @ project, [0.5, 0, 0, 0])


def test_one_update_lowers_critic_loss_on_a_fixed_batch():
    from kamma_jax.ddpg import CoreParams

    cfg = AgentConfig(hidden=(32, 32), batch_size=64, replay_capacity=64, learning_starts=64,
                      critic_lr=1e-3, gamma=0.99, tau=0.01, reward_scale=1.0)
    ddpg = DDPG(cfg, 6, 4)
    agent = ddpg.init(jax.random.PRNGKey(0))
    k = jax.random.split(jax.random.PRNGKey(1), 5)
    batch = replay.Transition(jax.random.normal(k[0], (64, 6)), jax.random.uniform(k[1], (64, 4)),
                              jax.random.normal(k[2], (64,)), jax.random.normal(k[3], (64, 6)),
                              jnp.zeros(64), jnp.zeros(64))
    hp = CoreParams.from_config(cfg, jnp.ones(4), 0.2)
    obs = ddpg.inputs(agent.obs_norm, batch.obs)
    y = ddpg._target(agent, batch, ddpg.inputs(agent.obs_norm, batch.next_obs), k[4], hp)
    before = float(ddpg.critic_loss(agent.critic, obs, batch, y, hp)[0])
    new, metrics = jax.jit(ddpg.update)(agent, batch, k[4], hp)
    after = float(ddpg.critic_loss(new.critic, obs, batch, y, hp)[0])
    np.testing.assert_allclose(float(metrics["critic_loss"]), before, rtol=1e-5)
    assert after < before
    # The target moved by tau of the way towards the new online parameters.
    leaf = lambda t: jax.tree.leaves(t)[0]  # noqa: E731
    np.testing.assert_allclose(leaf(new.target_critic),
                               0.99 * leaf(agent.target_critic) + 0.01 * leaf(new.critic),
                               rtol=1e-5, atol=1e-7)
