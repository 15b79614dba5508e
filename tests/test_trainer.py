"""The compiled training iteration on a tiny batch: seeds, determinism, retracing, stored data."""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from kamma_jax import config as C
from kamma_jax.packs import Variant, build_pack, make_env
from kamma_jax.trainer import AgentSpec, Trainer, actor_period, stack_specs
from tests.conftest import with_algo


class ThreeSeeds(NamedTuple):
    """Three seeds trained for four chunks of 25 iterations in one program."""
    specs: AgentSpec
    state: Any
    summaries: list[dict[str, np.ndarray]]
    cache_sizes: list[int]
    first_chunk: Any  # (agents, replay) after the first chunk, copied to the host (it donates)


@pytest.fixture(scope="module")
def three_seeds(tiny_trainer, tiny_cfg) -> ThreeSeeds:
    specs = stack_specs([AgentSpec.from_config(tiny_cfg, s) for s in (1, 2, 3)])
    state = tiny_trainer.init(specs)
    summaries, cache_sizes, first = [], [tiny_trainer.run_chunk._cache_size()], None
    for _ in range(4):
        state, m = tiny_trainer.run_chunk(state, specs, 25)
        first = jax.device_get((state.agent, state.replay)) if first is None else first
        summaries.append(jax.device_get(m))
        cache_sizes.append(tiny_trainer.run_chunk._cache_size())
    return ThreeSeeds(specs, state, summaries, cache_sizes, first)


def leaves(tree):
    return [np.asarray(x) for x in jax.tree.leaves(tree)]


def test_three_seeds_are_three_different_agents(three_seeds):
    state = three_seeds.state
    kernel = np.asarray(jax.tree.leaves(state.agent.actor)[0])
    assert kernel.shape[0] == 3
    assert not np.allclose(kernel[0], kernel[1]) and not np.allclose(kernel[1], kernel[2])
    assert not np.allclose(np.asarray(state.env_state.obs[0]), np.asarray(state.env_state.obs[1]))


def test_no_retrace_after_the_first_chunk(three_seeds):
    # The first chunk compiles (one new cache entry, unless another test compiled this shape
    # already); the next three reuse it.
    sizes = three_seeds.cache_sizes
    assert sizes[1] - sizes[0] <= 1 and sizes[1] >= 1
    assert sizes[2:] == [sizes[1]] * 3


def test_counters_and_updates(three_seeds, tiny_cfg):
    state, summaries = three_seeds.state, three_seeds.summaries
    # 4 chunks x 25 iterations x 4 envs = 400 env steps per agent: each env ends one episode.
    np.testing.assert_array_equal(np.asarray(state.env_steps), [400] * 3)
    np.testing.assert_array_equal(np.asarray(state.episodes), [4] * 3)
    np.testing.assert_array_equal(np.asarray(state.replay.count), [400] * 3)
    assert [int(s["episodes_finished"][0]) for s in summaries] == [0, 0, 0, 4]
    # Every env was reset at step 100: their step counters restart from zero.
    np.testing.assert_array_equal(np.asarray(state.env_state.info["steps"]), 0)
    # Updates start once 64 transitions are stored: after iteration 16 (16 x 4 = 64).
    assert int(summaries[0]["updates_done"][0]) == (25 - 15) * 2
    assert all(bool(x) for x in summaries[-1]["params_finite"])


def test_averaging_ships_a_mean_and_leaves_training_alone(tiny_trainer, tiny_cfg):
    """The same seed without averaging (the last actor shipped) and with it, packed: identical
    training (online actor, critic, replay). Updates start at iteration 16 (64 transitions
    stored); after it, one trained iteration, the average must be that actor exactly (rate 1/1:
    counted in iterations, not in the 2 updates each does), and 16 iterations later a mean that
    is not the last actor."""
    cfgs = [dataclasses.replace(tiny_cfg, agent=dataclasses.replace(
        tiny_cfg.agent, policy_average_steps=h)) for h in (0, 10**6)]
    specs = stack_specs([AgentSpec.from_config(c, 4) for c in cfgs])
    state, _ = tiny_trainer.run_chunk(tiny_trainer.init(specs), specs, 16)
    for last, avg in zip(leaves(state.agent.actor), leaves(state.agent.average_actor),
                         strict=True):
        np.testing.assert_array_equal(avg, last)
    state, _ = tiny_trainer.run_chunk(state, specs, 16)
    for a in leaves((state.agent.actor, state.agent.critic, state.replay.data)):
        np.testing.assert_array_equal(a[0], a[1])
    last, avg = leaves(state.agent.actor), leaves(state.agent.average_actor)
    for a, b in zip(last, avg, strict=True):
        np.testing.assert_array_equal(b[0], a[0])
        assert np.all(np.isfinite(b[1]))
    assert max(np.abs(a[1] - b[1]).max() for a, b in zip(last, avg, strict=True)) > 1e-5


def test_same_seed_gives_identical_results(tiny_trainer, tiny_cfg, three_seeds):
    specs = stack_specs([AgentSpec.from_config(tiny_cfg, s) for s in (1, 2, 3)])
    state = tiny_trainer.init(specs)
    for _ in range(4):
        state, _ = tiny_trainer.run_chunk(state, specs, 25)
    for a, b in zip(leaves(state.agent), leaves(three_seeds.state.agent), strict=True):
        np.testing.assert_array_equal(a, b)


def test_a_seed_alone_lives_the_episodes_it_lives_in_a_pack(tiny_trainer, tiny_cfg, three_seeds):
    """Seed 2 trained alone and as the second of three: the same initial networks, and after
    one chunk (100 transitions, 20 updates) the same stored transitions up to float rounding.
    The batched physics rounds differently by pack size (1e-5 relative in MJX's constraint
    forces before any update: measured 2e-5 in the stored observations, 7e-5 after the chunk),
    which the training then amplifies; that is why packed and solo runs of one seed are not
    bit-identical. Randomness drawn per pack position instead of per seed would give other
    commands, headings and noise: differences of order 0.1 to 1."""
    specs = stack_specs([AgentSpec.from_config(tiny_cfg, 2)])
    state = tiny_trainer.init(specs)
    packed_replay = three_seeds.first_chunk[1]
    init = jax.device_get(tiny_trainer.init(three_seeds.specs).agent)
    for a, b in zip(leaves(state.agent), leaves(init), strict=True):
        np.testing.assert_array_equal(a[0], b[1])
    state, _ = tiny_trainer.run_chunk(state, specs, 25)
    assert int(state.replay.count[0]) == int(packed_replay.count[1]) == 100
    for a, b in zip(leaves(state.replay.data), leaves(packed_replay.data), strict=True):
        np.testing.assert_allclose(a[0], b[1], atol=1e-3)


def test_cpu_env_blocks_are_the_largest_divisor_within_the_safe_batch(monkeypatch):
    """jaxlib 0.10's CPU LAPACK race (docs/training.md): 512 envs in one batch have not hung,
    1,024 hang one run in three; blocks keep every agent x env batch within 512."""
    from kamma_jax import trainer

    monkeypatch.setattr(jax, "default_backend", lambda: "cpu")
    monkeypatch.setattr(jax, "__version_info__", (0, 10, 2))
    assert trainer.env_block(1, 512) is None and trainer.env_block(2, 256) is None
    assert trainer.env_block(1, 1024) == 512 and trainer.env_block(4, 256) == 128
    assert trainer.env_block(5, 1000) == 100  # 512 // 5 = 102; 100 divides 1,000
    assert trainer.env_block(3, 4 * 97) == 97  # 170 allowed; 388's divisors: 97, 194, ...
    assert trainer.env_block(600, 32) == 1
    monkeypatch.setattr(jax, "__version_info__", (0, 11, 2))
    assert trainer.env_block(1, 4096) is None
    monkeypatch.setattr(jax, "__version_info__", (0, 10, 2))
    monkeypatch.setattr(jax, "default_backend", lambda: "gpu")
    assert trainer.env_block(90, 256) is None


def test_blocked_vmap_scans_blocks_of_rows_in_order():
    from kamma_jax.trainer import blocked_vmap

    x = jnp.arange(12.0).reshape(6, 2)
    fn = lambda row, c: (row * c, row.sum())  # noqa: E731
    c = jnp.arange(6.0)
    got, want = blocked_vmap(fn, 2)(x, c), (x * c[:, None], x.sum(1))
    for a, b in zip(got, want, strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    jaxpr = str(jax.make_jaxpr(blocked_vmap(fn, 2))(x, c))
    assert "scan" in jaxpr and "length=3" in jaxpr


def test_a_pack_stepped_in_cpu_blocks_stores_what_one_batch_stores(monkeypatch, tiny_cfg,
                                                                    three_seeds):
    """Three seeds x 4 envs with the safe batch set to 6: the envs step in blocks of 2 (a scan
    of two vmaps per agent), and the chunk stores the transitions the one-batch program stored,
    up to the physics' batch-size rounding (see the solo-vs-pack test above)."""
    from kamma_jax import trainer

    monkeypatch.setattr(trainer, "CPU_SAFE_BATCH", 6)
    monkeypatch.setattr(jax, "default_backend", lambda: "cpu")
    monkeypatch.setattr(jax, "__version_info__", (0, 10, 2))
    assert trainer.env_block(3, tiny_cfg.train.num_envs) == 2
    blocked = Trainer(make_env(tiny_cfg), tiny_cfg)
    state, _ = blocked.run_chunk(blocked.init(three_seeds.specs), three_seeds.specs, 25)
    packed_replay = three_seeds.first_chunk[1]
    np.testing.assert_array_equal(np.asarray(state.replay.count), [100] * 3)
    for a, b in zip(leaves(state.replay.data), leaves(packed_replay.data), strict=True):
        np.testing.assert_allclose(a, b, atol=1e-3)


def test_actor_period_divides_every_packed_agents_delay():
    td3 = lambda d: C.AgentConfig(core="td3", policy_delay=d)  # noqa: E731
    assert actor_period([td3(2)]) == 2
    assert actor_period([td3(2), td3(4)]) == 2
    assert actor_period([td3(2), td3(3)]) == 1
    assert actor_period([td3(2), C.AgentConfig(core="ddpg", policy_delay=2)]) == 1


def test_actor_steps_left_out_where_not_due_change_nothing(tiny_trainer, tiny_cfg, three_seeds):
    """TD3 with delay 2: compiling the actor step only into every second update gives the agent
    that computing it at every update and discarding it gives. One chunk (20 updates, 10 actor
    steps): the two programs are compiled apart, so they agree to float rounding, which later
    chunks amplify through the physics (1e-4 after four, in a CI run); an actor step at the
    wrong update moves each actor weight by an Adam step, about actor_lr = 3e-4: hundreds of
    times the tolerance."""
    trainer = Trainer(make_env(tiny_cfg), tiny_cfg, actor_period=2)
    assert trainer.actor_period == 2
    specs = three_seeds.specs
    state, m = trainer.run_chunk(trainer.init(specs), specs, 25)
    assert np.all(np.isfinite(np.asarray(m["actor_loss"])))
    for a, b in zip(leaves(state.agent), leaves(three_seeds.first_chunk[0]), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)


@pytest.fixture(scope="module")
def mixed_pack(tiny_trainer, tiny_cfg):
    """KAMMA and KAMMA-IL at p = 1 then p = 0.5, packed in the same compiled program."""
    import dataclasses

    def spec(algo, decay):
        cfg = with_algo(tiny_cfg, algo)
        cfg = dataclasses.replace(cfg, schedule=dataclasses.replace(cfg.schedule,
                                                                    decay_steps=decay))
        return AgentSpec.from_config(cfg, 5)

    specs = stack_specs([spec("kamma", 10**9), spec("kamma-il", 200), spec("ka-ddpg", 200)])
    state = tiny_trainer.init(specs)
    state, _ = tiny_trainer.run_chunk(state, specs, 25)
    return specs, state


def expert_u(env, obs):
    return 0.5 * (jax.vmap(env.expert_action)(jnp.asarray(obs)) + 1.0)


def test_stored_actions_are_the_applied_ones(mixed_pack, tiny_trainer):
    _, state = mixed_pack
    data = jax.tree.map(lambda x: np.asarray(x[0, :100]), state.replay.data)
    # KAMMA with p = 1 for the whole run: the expert applied every action.
    np.testing.assert_allclose(data.action, expert_u(tiny_trainer.env, data.obs), atol=1e-5)


def test_kamma_il_stores_only_the_guiding_reward(mixed_pack, tiny_trainer):
    _, state = mixed_pack
    data = jax.tree.map(lambda x: np.asarray(x[1, :100]), state.replay.data)
    guide = -np.linalg.norm(data.action - expert_u(tiny_trainer.env, data.obs), axis=-1)
    np.testing.assert_allclose(data.reward, guide, atol=1e-5)
    # The expert acted in about p of the steps (p falls from 1 to 0.5 over these 100 steps),
    # and the agent in the rest, so the guiding reward is sometimes non-zero.
    assert np.mean(guide == 0) > 0.5 and np.mean(guide < 0) > 0.05


def test_ka_ddpg_applies_blend(mixed_pack, tiny_trainer):
    _, state = mixed_pack
    data = jax.tree.map(lambda x: np.asarray(x[2, :4]), state.replay.data)
    # At the very first step p = 1 exactly: the blend is all expert.
    np.testing.assert_allclose(data.action, expert_u(tiny_trainer.env, data.obs), atol=1e-5)


def test_trainer_refuses_an_env_without_four_wheel_actions(tiny_cfg):
    from kamma_jax.envs import SkidSteerEnv, TaskParams
    from kamma_jax.trainer import Trainer

    with pytest.raises(ValueError, match="takes 2 action dimensions"):
        Trainer(SkidSteerEnv(task=TaskParams(action_dim=2)), tiny_cfg)


def test_a_pack_compiles_the_caps_terms_in_only_where_an_agent_uses_them(tiny_cfg):
    off = C.override(tiny_cfg, ["agent.smooth_temporal=0"])
    smooth = C.override(tiny_cfg, ["agent.smooth_temporal=0.5"])
    mixed = build_pack([Variant("plain", off, (0,)), Variant("caps", smooth, (0,))])
    plain = build_pack([Variant("plain", off, (0, 1))])
    assert mixed.trainer.ddpg.smoothing and not plain.trainer.ddpg.smoothing
    np.testing.assert_allclose(np.asarray(mixed.specs.core.smooth_temporal), [0.0, 0.5])


def test_policy_change_is_the_noise_free_actions_step_to_step_change(tiny_trainer, tiny_cfg):
    # One iteration from the start (the replay is empty, so no update changes the policy): the
    # metric is the mean over envs of sum over wheels (mu(s') - mu(s))^2, recomputed here from
    # the stored transition and the policy's parameters, with the exploration noise left out.
    spec = AgentSpec.from_config(tiny_cfg, 7)
    ts = tiny_trainer.init(stack_specs([spec]))
    one = jax.tree.map(lambda x: x[0], ts)
    new, m = jax.jit(tiny_trainer._iteration)(spec, one)
    params = new.agent.policy_params
    stored = jax.tree.map(lambda x: np.asarray(x[:tiny_cfg.train.num_envs]), new.replay.data)
    mu = np.asarray(tiny_trainer.ddpg.policy(params, jnp.asarray(stored.obs)))
    mu_next = np.asarray(tiny_trainer.ddpg.policy(params, jnp.asarray(stored.next_obs)))
    expected = np.mean(np.sum((mu_next - mu) ** 2, -1))  # KAMMA 4D: one slot per wheel
    assert expected > 0
    np.testing.assert_allclose(float(m["policy_change"]), expected, rtol=1e-5)


def test_a_privileged_critic_pack_stores_the_noise_free_views_beside_the_noisy_ones(tiny_cfg):
    noisy = C.override(tiny_cfg, ["task.obs_noise_v=0.2", "task.obs_noise_omega=0.2"])
    asym = C.override(noisy, ["agent.critic_privileged=true"])
    plain = build_pack([Variant("plain", noisy, (0,))])
    assert plain.trainer.init(plain.specs).replay.data.critic_obs is None  # nothing stored
    mixed = build_pack([Variant("plain", noisy, (0,)), Variant("asym", asym, (0,))])
    np.testing.assert_array_equal(np.asarray(mixed.specs.core.privileged_critic), [0.0, 1.0])
    spec = jax.tree.map(lambda x: x[1], mixed.specs)
    one = jax.tree.map(lambda x: x[1], mixed.trainer.init(mixed.specs))
    new, _ = jax.jit(mixed.trainer._iteration)(spec, one)
    n = tiny_cfg.train.num_envs
    data = jax.tree.map(lambda x: np.asarray(x[:n]), new.replay.data)
    # From rest, both views of the first state are the command and its errors; after the step
    # the critic's view is the true motion (info), the actor's the noisy one (std 0.2).
    np.testing.assert_array_equal(data.critic_obs, data.obs)
    command = np.asarray(new.env_state.info["command"])
    speed, yaw = np.asarray(new.env_state.info["speed"]), np.asarray(new.env_state.info["yaw_rate"])
    np.testing.assert_allclose(data.next_critic_obs[:, 2], command[:, 0] - speed, atol=1e-6)
    np.testing.assert_allclose(data.next_critic_obs[:, 3], command[:, 1] - yaw, atol=1e-6)
    assert np.all(np.abs(data.next_obs[:, 2:4] - data.next_critic_obs[:, 2:4]) > 1e-4)
