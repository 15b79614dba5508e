"""The robust core's ingredients, each against a value derived by hand or a property it must have."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from kamma_jax import config as C
from kamma_jax import normalization, replay
from kamma_jax.config import AgentConfig
from kamma_jax.ddpg import DDPG, CoreParams
from kamma_jax.networks import MLP
from kamma_jax.trainer import AgentSpec, stack_specs

BONUS = 0.2


def _agent(**kw):
    """A small agent; every option a test does not set is off (scale 1, no bound, no penalty,
    no LayerNorm, no fine inputs: the networks see the 6 observations, no CAPS)."""
    kw = {"reward_scale": 1.0, "q_bound": False, "actor_preact_penalty": 0.0,
          "critic_layernorm": False, "fine_inputs": 0.0, "smooth_temporal": 0.0, **kw}
    cfg = AgentConfig(hidden=(16, 16), batch_size=32, replay_capacity=64, learning_starts=32,
                      **kw)
    ddpg = DDPG(cfg, 6, 4)
    return cfg, ddpg, ddpg.init(jax.random.PRNGKey(3))


def _batch(reward=None, terminal=None, n=32):
    k = jax.random.split(jax.random.PRNGKey(4), 4)
    r = jax.random.normal(k[2], (n,)) if reward is None else jnp.full((n,), reward)
    d = jnp.zeros(n) if terminal is None else terminal
    return replay.Transition(jax.random.normal(k[0], (n, 6)), jax.random.uniform(k[1], (n, 4)), r,
                             jax.random.normal(k[3], (n, 6)), d, jnp.zeros(n))


def test_running_norm_equals_the_statistics_of_all_batches():
    rng = np.random.default_rng(0)
    a, b = rng.normal(2.0, 3.0, (50, 6)), rng.normal(-1.0, 0.5, (30, 6))
    norm = normalization.update(normalization.update(normalization.init(6), jnp.asarray(a)),
                                jnp.asarray(b))
    both = np.concatenate([a, b])
    np.testing.assert_allclose(norm.mean, both.mean(0), rtol=1e-5)
    np.testing.assert_allclose(norm.var, both.var(0), rtol=1e-4)
    # A constant column is not blown up: its std is floored.
    const = normalization.update(normalization.init(1), jnp.full((10, 1), 0.0))
    assert float(normalization.apply(const, jnp.array([1e-4]))[0]) == pytest.approx(0.1)


def test_fine_inputs_resolve_small_errors_around_zero_not_the_mean():
    # A speed error of mean 0.3 and std 0.5 m/s: 0.01 m/s normalises to (0.01 - 0.3) / 0.5 =
    # -0.58, and its fine input at gain 10 is tanh(10 * 0.01 / 0.5) = tanh(0.2) = 0.19738.
    norm = normalization.RunningNorm(jnp.array([0.3]), jnp.array([0.25]), jnp.array(100.0))
    x = normalization.features(norm, jnp.array([[0.01], [-0.01]]), fine=10.0)
    np.testing.assert_allclose(x, [[-0.58, 0.19738], [-0.62, -0.19738]], atol=1e-5)
    assert normalization.input_dim(6, 10.0) == 12 and normalization.input_dim(6) == 6
    np.testing.assert_allclose(normalization.features(norm, jnp.array([[0.01]])), [[-0.58]], atol=1e-6)
    with pytest.raises(ValueError, match="agent.fine_inputs"):
        C.from_dict({"agent": {"fine_inputs": -1.0}})


def test_td3_target_takes_the_smaller_target_critic():
    cfg, ddpg, agent = _agent(core="td3", gamma=0.9, target_noise=0.0)
    hp = CoreParams.from_config(cfg, jnp.ones(4), BONUS)
    batch = _batch(terminal=jnp.arange(32) % 2)
    y = ddpg._target(agent, batch, batch.next_obs, jax.random.PRNGKey(0), hp)
    a_next = jax.nn.sigmoid(ddpg.actor.apply(agent.target_actor, batch.next_obs))
    q = np.asarray(ddpg.critic.apply(agent.target_critic, batch.next_obs, a_next))
    assert q.shape == (32, 2) and not np.allclose(q[:, 0], q[:, 1])
    expect = np.asarray(batch.reward) + 0.9 * (1 - np.arange(32) % 2) * q.min(-1)
    np.testing.assert_allclose(y, expect, rtol=1e-5, atol=1e-6)
    ddpg_hp = hp.replace(td3=jnp.float32(0))
    y0 = ddpg._target(agent, batch, batch.next_obs, jax.random.PRNGKey(0), ddpg_hp)
    np.testing.assert_allclose(y0, np.asarray(batch.reward) + 0.9 * (1 - np.arange(32) % 2) *
                               q[:, 0], rtol=1e-5, atol=1e-6)


def test_target_smoothing_noise_is_clipped():
    cfg, ddpg, agent = _agent(core="td3", target_noise=10.0, target_noise_clip=0.05)
    hp = CoreParams.from_config(cfg, jnp.ones(4), BONUS)
    batch = _batch()
    calls = []
    real = ddpg.critic.apply

    def spy(params, obs, action, ln=False):
        calls.append(action)
        return real(params, obs, action, ln)

    ddpg.critic.apply = spy  # record the target action the target critic sees
    try:
        ddpg._target(agent, batch, batch.next_obs, jax.random.PRNGKey(1), hp)
    finally:
        del ddpg.critic.apply
    clean = jax.nn.sigmoid(ddpg.actor.apply(agent.target_actor, batch.next_obs))
    shift = np.abs(np.asarray(calls[0]) - np.clip(np.asarray(clean), 0, 1))
    assert shift.max() <= 0.05 + 1e-6 and shift.max() > 0.04


def test_bounded_target_and_reward_scale():
    # Largest return: scale x bonus / (1 - gamma) = 0.1 x 0.2 / 0.01 = 2.0.
    cfg, ddpg, agent = _agent(gamma=0.99, reward_scale=0.1, q_bound=True)
    hp = CoreParams.from_config(cfg, jnp.ones(4), BONUS)
    assert float(hp.q_max) == pytest.approx(2.0)
    y = ddpg._target(agent, _batch(reward=1e4), _batch().next_obs, jax.random.PRNGKey(0), hp)
    np.testing.assert_allclose(y, 2.0, rtol=1e-6)
    # A negative reward is only scaled: y = 0.1 r + 0.99 Q' (below the bound).
    free = hp.replace(q_max=jnp.float32(jnp.inf))
    b = _batch(reward=-50.0, terminal=jnp.ones(32))
    np.testing.assert_allclose(ddpg._target(agent, b, b.next_obs, jax.random.PRNGKey(0), free),
                               -5.0, rtol=1e-6)
    # Logged Q is in reward units: the critic's raw output divided by the scale.
    _, m = ddpg.update(agent, b, jax.random.PRNGKey(0), hp)
    q_raw = ddpg.critic.apply(agent.critic, b.obs, b.action)[..., 0].mean()
    assert float(m["q_mean"]) == pytest.approx(float(q_raw) / 0.1, rel=1e-5)


def test_policy_delay_updates_actor_and_targets_every_second_step():
    cfg, ddpg, agent = _agent(core="td3", policy_delay=2)
    hp = CoreParams.from_config(cfg, jnp.ones(4), BONUS)
    leaf = lambda t: np.asarray(jax.tree.leaves(t)[0])  # noqa: E731
    b = _batch()
    one, _ = ddpg.update(agent, b, jax.random.PRNGKey(0), hp)
    two, _ = ddpg.update(one, b, jax.random.PRNGKey(1), hp)
    assert not np.allclose(leaf(one.actor), leaf(agent.actor))
    np.testing.assert_array_equal(leaf(two.actor), leaf(one.actor))
    np.testing.assert_array_equal(leaf(two.target_critic), leaf(one.target_critic))
    assert not np.allclose(leaf(two.critic), leaf(one.critic))  # the critic learns every step


def test_preactivation_penalty_adds_its_weight_times_mean_squared_preactivation():
    cfg, ddpg, agent = _agent(actor_preact_penalty=0.5)
    mask = jnp.array([1.0, 1.0, 0.0, 0.0])  # a 2D learner: only two slots count
    hp = CoreParams.from_config(cfg, mask, BONUS)
    obs = _batch().obs
    z = np.asarray(ddpg.actor.apply(agent.actor, obs))
    with_p = ddpg.actor_loss(agent.actor, agent.critic, obs, hp)
    without = ddpg.actor_loss(agent.actor, agent.critic, obs, hp.replace(
        preact_penalty=jnp.float32(0)))
    assert float(with_p - without) == pytest.approx(0.5 * np.mean(z[:, :2] ** 2), rel=1e-4)


def test_caps_terms_add_their_weights_times_the_mean_squared_change_of_the_policy():
    cfg, ddpg, agent = _agent(smooth_temporal=0.3, smooth_spatial=0.7, smooth_sigma=0.5)
    mask = jnp.array([1.0, 1.0, 0.0, 0.0])  # only the used slots count
    hp = CoreParams.from_config(cfg, mask, BONUS)
    b, key = _batch(), jax.random.PRNGKey(9)
    mu = lambda x: 1 / (1 + np.exp(-np.asarray(ddpg.actor.apply(agent.actor, x))))  # noqa: E731
    near = np.asarray(b.obs) + 0.5 * np.asarray(jax.random.normal(key, b.obs.shape))
    temporal = np.mean((mu(b.obs) - mu(b.next_obs))[:, :2] ** 2)
    spatial = np.mean((mu(b.obs) - mu(near))[:, :2] ** 2)
    plain = ddpg.actor_loss(agent.actor, agent.critic, b.obs, hp)  # no successors: no terms
    full = ddpg.actor_loss(agent.actor, agent.critic, b.obs, hp, b.next_obs, key)
    assert float(full - plain) == pytest.approx(0.3 * temporal + 0.7 * spatial, rel=1e-4)
    # Off in the config: compiled out, the loss is the plain one whatever is passed.
    _, off, _ = _agent()
    assert not off.smoothing
    assert float(off.actor_loss(agent.actor, agent.critic, b.obs, hp, b.next_obs, key)) == (
        pytest.approx(float(plain), rel=1e-6))


def test_caps_temporal_term_compares_with_the_one_step_successor_of_an_n_step_batch():
    """An n-step batch's next_obs is n steps on; `successor` (the start's own next state) is what
    the temporal term compares with. A successor equal to the state leaves no temporal term: the
    actor loss is the one of a config without it, while the n-step next_obs would add one."""
    cfg, ddpg, agent = _agent(smooth_temporal=5.0, core="ddpg")
    hp = CoreParams.from_config(cfg, jnp.ones(4), BONUS)
    b, key = _batch(), jax.random.PRNGKey(5)
    loss = lambda h, **kw: float(ddpg.update(agent, b, key, h, jnp.full(32, 3), **kw)[1][  # noqa: E731
        "actor_loss"])
    off = loss(hp.replace(smooth_temporal=jnp.float32(0)), successor=b.obs)
    assert loss(hp, successor=b.obs) == pytest.approx(off, rel=1e-6)
    assert loss(hp) > off + 1e-3


def test_caps_temporal_term_pulls_the_policy_of_successive_states_together():
    """With the critic's pull taken out (a zero critic), actor steps on the temporal term alone
    shrink the change of mu from each state to its successor."""
    cfg, ddpg, agent = _agent(smooth_temporal=1.0, actor_lr=3e-3)
    hp = CoreParams.from_config(cfg, jnp.ones(4), BONUS)
    agent = agent.replace(critic=jax.tree.map(jnp.zeros_like, agent.critic))
    b = _batch()
    gap = lambda a: float(jnp.mean((ddpg.policy(a.policy_params, b.obs)  # noqa: E731
                                    - ddpg.policy(a.policy_params, b.next_obs)) ** 2))
    step = jax.jit(lambda a, k: ddpg._actor_step(a, b.obs, b.next_obs, k, hp, jnp.bool_(True),
                                                 jnp.float32(1))[0])
    before = gap(agent)
    for i in range(50):
        agent = step(agent, jax.random.PRNGKey(i))
    assert gap(agent) < 0.2 * before


@pytest.mark.parametrize("field", ["smooth_temporal", "smooth_spatial", "smooth_sigma"])
def test_negative_caps_weights_are_refused(field):
    with pytest.raises(ValueError, match=f"agent.{field} must be a finite number >= 0"):
        AgentConfig(**{field: -0.1})


def test_layernorm_makes_the_critic_blind_to_the_scale_of_a_layer():
    mlp = MLP((8, 8), 1)
    x = jax.random.normal(jax.random.PRNGKey(0), (5, 3))
    params = mlp.init(jax.random.PRNGKey(1), x, True)
    scaled = jax.tree_util.tree_map_with_path(
        lambda p, v: v * 10 if "Dense_0" in jax.tree_util.keystr(p) else v, params)
    np.testing.assert_allclose(mlp.apply(scaled, x, True), mlp.apply(params, x, True), rtol=2e-4,
                               atol=1e-5)
    assert not np.allclose(mlp.apply(scaled, x, False), mlp.apply(params, x, False), atol=1e-3)


@pytest.fixture(scope="module")
def robust_pack(tiny_trainer, tiny_cfg):
    """Three agents in the tiny trainer's compiled program: truncation as terminal, per-env
    noise, observation normalisation (four chunks = 100 iterations = one episode per env)."""
    def spec(**agent):
        cfg = dataclasses.replace(tiny_cfg, agent=dataclasses.replace(tiny_cfg.agent, **agent))
        return AgentSpec.from_config(cfg, 7)

    specs = stack_specs([spec(bootstrap_truncation=False, obs_norm=False),
                         spec(noise_std=0.05, noise_std_max=0.4), spec(obs_norm=True)])
    state = tiny_trainer.init(specs)
    first_noise = np.asarray(state.env_noise)
    for _ in range(4):
        state, _ = tiny_trainer.run_chunk(state, specs, 25)
    return state, first_noise


def test_truncation_is_terminal_only_when_asked(robust_pack, tiny_trainer):
    state, _ = robust_pack
    data = jax.tree.map(np.asarray, state.replay.data)
    last = slice(396, 400)  # iteration 100: every env hits the time limit
    np.testing.assert_array_equal(data.truncated[0, last], 1.0)
    np.testing.assert_array_equal(data.terminal[0, last], 1.0)   # bootstrap_truncation=false
    np.testing.assert_array_equal(data.terminal[1, last], 0.0)   # default: bootstrap through
    assert data.terminal[0, :396].max() == 0.0


def test_per_env_noise_levels_are_drawn_in_range_and_redrawn_at_reset(robust_pack):
    state, first = robust_pack
    assert np.all(first[1] >= 0.05) and np.all(first[1] <= 0.4) and np.ptp(first[1]) > 0.01
    np.testing.assert_allclose(first[0], 0.1)  # noise_std_max below noise_std: fixed level
    now = np.asarray(state.env_noise)
    assert not np.allclose(now[1], first[1])  # every env was reset once


def test_observation_normaliser_tracks_every_observation_acted_on(robust_pack):
    state, _ = robust_pack
    obs = np.asarray(state.replay.data.obs[2, :400])
    np.testing.assert_allclose(state.agent.obs_norm.mean[2], obs.mean(0), rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(state.agent.obs_norm.var[2], obs.var(0), rtol=1e-3, atol=1e-8)
    # Agents without normalisation keep identity statistics.
    np.testing.assert_array_equal(state.agent.obs_norm.mean[0], 0.0)
    np.testing.assert_array_equal(state.agent.obs_norm.var[0], 1.0)


def test_n_step_target_discounts_by_gamma_to_the_steps_summed():
    # y = r + gamma^k Q'(s'): with r = 0 and no terminal, the k-step target is gamma^(k - 1)
    # times the one-step one, for the same s' and target-noise key.
    cfg, ddpg, agent = _agent(gamma=0.9)
    hp = CoreParams.from_config(cfg, jnp.ones(4), BONUS)
    b = _batch(reward=0.0)
    one = ddpg._target(agent, b, b.next_obs, jax.random.PRNGKey(0), hp)
    steps = jnp.tile(jnp.array([1, 2, 3, 4]), 8)
    y = ddpg._target(agent, b, b.next_obs, jax.random.PRNGKey(0), hp, steps)
    np.testing.assert_allclose(y, np.asarray(one) * 0.9 ** (np.asarray(steps) - 1.0), rtol=1e-5)


def test_privileged_critic_learns_from_the_critic_view_and_the_actor_from_its_own():
    cfg, ddpg, agent = _agent(critic_privileged=True, core="ddpg")
    hp = CoreParams.from_config(cfg, jnp.ones(4), BONUS)
    leaves = lambda t: np.concatenate([np.ravel(x) for x in jax.tree.leaves(t)])  # noqa: E731
    k = jax.random.split(jax.random.PRNGKey(11), 3)
    b = _batch()
    views = b.replace(critic_obs=jax.random.normal(k[0], b.obs.shape),
                      next_critic_obs=jax.random.normal(k[1], b.obs.shape))
    key = jax.random.PRNGKey(0)
    new = ddpg.update(agent, views, key, hp)[0]
    # The critic regresses Q(critic_obs, a) on r + gamma Q'(next_critic_obs, mu'(next_obs)):
    # another actor view of s (obs) leaves its step unchanged, another critic view does not.
    other_obs = ddpg.update(agent, views.replace(obs=jax.random.normal(k[2], b.obs.shape)),
                            key, hp)[0]
    np.testing.assert_array_equal(leaves(other_obs.critic), leaves(new.critic))
    assert not np.allclose(leaves(other_obs.actor), leaves(new.actor))
    other_view = ddpg.update(agent, views.replace(critic_obs=b.obs), key, hp)[0]
    assert not np.allclose(leaves(other_view.critic), leaves(new.critic))
    # Views equal to the actor's make it the plain critic; a flag of 0 ignores stored views.
    same = ddpg.update(agent, b.replace(critic_obs=b.obs, next_critic_obs=b.next_obs), key, hp)[0]
    plain = ddpg.update(agent, b, key, hp.replace(privileged_critic=jnp.float32(0.0)))[0]
    ignored = ddpg.update(agent, views, key, hp.replace(privileged_critic=jnp.float32(0.0)))[0]
    for got in (same, ignored):
        np.testing.assert_allclose(leaves(got.critic), leaves(plain.critic), rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(leaves(got.actor), leaves(plain.actor), rtol=1e-6, atol=1e-7)


def test_learning_rates_follow_the_cosine_anneal():
    # Cosine from 1 to lr_final = 0.1 over 100 updates: 0.1 + 0.9 (1 + cos(pi t / 100)) / 2.
    cfg, ddpg, agent = _agent(lr_final=0.1)
    hp = CoreParams.from_config(cfg, jnp.ones(4), BONUS, total_updates=100)
    for t, want in ((0, 1.0), (25, 0.1 + 0.9 * (1 + np.sqrt(0.5)) / 2), (50, 0.55), (100, 0.1),
                    (400, 0.1)):
        assert float(hp.lr_factor(jnp.int32(t))) == pytest.approx(want, rel=1e-6)
    # Adam's step is linear in its rate: halfway, both networks move 0.55 x the constant-rate step
    # (the actor on the same critic: in `update` it steps on the critic just updated).
    leaf = lambda t: np.asarray(jax.tree.leaves(t)[0])  # noqa: E731
    mid = agent.replace(updates=jnp.int32(50))
    const = CoreParams.from_config(dataclasses.replace(cfg, lr_final=1.0), jnp.ones(4), BONUS,
                                   total_updates=100)
    b = _batch()
    steps = {
        "critic": [leaf(ddpg.update(mid, b, jax.random.PRNGKey(0), p, actor=False)[0].critic)
                   for p in (hp, const)],
        "actor": [leaf(ddpg._actor_step(mid, b.obs, b.next_obs, jax.random.PRNGKey(1), p,
                                        jnp.bool_(True), p.lr_factor(mid.updates))[0].actor)
                  for p in (hp, const)]}
    for name, (annealed, plain) in steps.items():
        full = plain - leaf(getattr(agent, name))
        assert np.abs(full).max() > 0
        np.testing.assert_allclose(annealed - leaf(getattr(agent, name)), 0.55 * full, rtol=1e-4,
                                   atol=1e-9)
    # The actor step of an update takes that update's factor, not the next one's: over a
    # one-update horizon to lr_final = 0 the factor is 1 at update 0 and 0 from update 1 on, so
    # the first update must move the actor (DDPG core: the actor steps on every update).
    ddpg_cfg = dataclasses.replace(cfg, lr_final=0.0, core="ddpg")
    one = CoreParams.from_config(ddpg_cfg, jnp.ones(4), BONUS, total_updates=1)
    first = ddpg.update(agent, b, jax.random.PRNGKey(0), one)[0]
    assert np.abs(leaf(first.actor) - leaf(agent.actor)).max() > 0
    assert np.abs(leaf(first.critic) - leaf(agent.critic)).max() > 0


def test_shipped_actor_is_the_running_mean_then_the_moving_average_of_the_actors():
    # Horizon 4: after n = 1, 2, 3, 4 trained iterations the rate is max(1/4, 1/n), so the
    # average is the plain mean of the actors so far; at n = 5 and 6 it moves 1/4 of the way.
    # Actors whose every weight is the iteration's number: means 1, 1.5, 2, 2.5, then
    # 2.5 + (5 - 2.5) / 4 = 3.125 and 3.125 + (6 - 3.125) / 4 = 3.84375.
    cfg, ddpg, agent = _agent(policy_average_steps=4)
    hp = CoreParams.from_config(cfg, jnp.ones(4), BONUS)
    const = lambda c: jax.tree.map(lambda x: jnp.full_like(x, c), agent.actor)  # noqa: E731
    for n, want in enumerate((1.0, 1.5, 2.0, 2.5, 3.125, 3.84375), start=1):
        agent = DDPG.average(agent.replace(actor=const(float(n))), hp, jnp.int32(n))
        for leaf in jax.tree.leaves(agent.average_actor):
            np.testing.assert_allclose(np.asarray(leaf), want, rtol=1e-6)
        assert agent.shipped_params.actor is agent.average_actor
    # Before any trained iteration, and with averaging off, the shipped actor is the online one.
    fresh = const(7.0)
    off = CoreParams.from_config(dataclasses.replace(cfg, policy_average_steps=0), jnp.ones(4),
                                 BONUS)
    for params, n in ((hp, 0), (off, 9)):
        got = DDPG.average(agent.replace(actor=fresh), params, jnp.int32(n)).average_actor
        for leaf in jax.tree.leaves(got):
            np.testing.assert_array_equal(np.asarray(leaf), 7.0)
