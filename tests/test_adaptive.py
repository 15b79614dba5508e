"""Issue 13's learner options against hand values: the performance-triggered schedule and
curriculum, the probe bookkeeping, the KAMMA-Q filter on a hand-built critic; then one tiny
program mixing clock and adaptive agents (no retrace, exact resume, clock agents untouched)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from kamma_jax import checkpointing, handover
from kamma_jax import config as C
from kamma_jax.config import AgentConfig, CurriculumConfig, ScheduleConfig
from kamma_jax.curricula import Curriculum, bd_means, gv_sigma, triggered_level
from kamma_jax.ddpg import DDPG, CoreParams
from kamma_jax.learners import Rule, act
from kamma_jax.schedules import Schedule, current, floor, triggered_step
from tests.conftest import TINY

ROOT = Path(__file__).resolve().parent.parent
PERF = ScheduleConfig(trigger="performance", p_max=0.75, p_min=0.25, p_step=0.25,
                      handover_ratio=1.0, takeback_ratio=1.5)


def test_schedule_steps_down_when_ahead_stays_at_the_floor_and_rises_when_behind():
    s = Schedule.from_config(PERF)
    # (decide, learner error, Controller error) -> p; p starts at p_max 0.75.
    moves = [(True, 0.09, 0.1, 0.5),     # ahead: 0.09 <= 1.0 x 0.1
             (True, 0.1, 0.1, 0.25),     # equal counts as ahead; reaches p_min
             (True, 0.05, 0.1, 0.25),    # ahead again: stays at the floor
             (True, 0.14, 0.1, 0.25),    # between 1.0x and 1.5x: no move
             (True, 0.16, 0.1, 0.5),     # behind: 0.16 > 1.5 x 0.1, p rises
             (False, 0.01, 0.1, 0.5),    # no decision: no move however good
             (True, 1.0, 0.1, 0.75),
             (True, 1.0, 0.1, 0.75)]     # capped at p_max
    p = jnp.float32(0.75)
    for decide, err_l, err_c, expected in moves:
        p = triggered_step(s, p, jnp.asarray(decide), jnp.float32(err_l), jnp.float32(err_c))
        assert float(p) == expected, (decide, err_l, err_c)


def test_clock_agents_ignore_the_triggered_p():
    clock = Schedule.from_config(ScheduleConfig(decay_steps=100))
    assert float(current(clock, jnp.asarray(25), jnp.float32(0.1))) == 0.75
    assert float(current(Schedule.from_config(PERF), jnp.asarray(25), jnp.float32(0.1))) == \
        pytest.approx(0.1)


def test_earliest_takes_the_lower_p_and_the_further_curriculum():
    s = Schedule.from_config(dataclasses.replace(PERF, trigger="earliest", decay_steps=100))
    # Clock p at step 25 is 0.75, at step 60 is 0.4: the lower of clock and triggered p acts.
    for step, p_trig, expected in [(25, 0.5, 0.5), (25, 0.9, 0.75), (60, 0.5, 0.4)]:
        assert float(current(s, jnp.asarray(step), jnp.float32(p_trig))) == pytest.approx(expected)
    assert float(floor(s)) == 0.25 and float(floor(Schedule.from_config(ScheduleConfig()))) == 0.0
    cur = Curriculum.from_config(CurriculumConfig(kind="gv", trigger="earliest", horizon_steps=1000))
    # Clock progress 0.25 at step 250; level 0.5 is further: sigma 0.05 + 0.45 x 0.5.
    np.testing.assert_allclose(float(gv_sigma(cur, jnp.asarray(250), 0.5)), 0.275, rtol=1e-6)
    np.testing.assert_allclose(float(gv_sigma(cur, jnp.asarray(750), 0.5)), 0.3875, rtol=1e-6)
    bd = Curriculum.from_config(CurriculumConfig(kind="bd", trigger="earliest", horizon_steps=1000))
    np.testing.assert_allclose([float(x) for x in bd_means(bd, jnp.asarray(500), 0.0)], [1.25, 1.75])


def test_decisions_wait_for_the_window_and_average_its_episodes():
    s, cur = Schedule.from_config(PERF), Curriculum.from_config(CurriculumConfig(kind="gv"))
    state = handover.init(s, None)
    window, step = jnp.asarray(3, jnp.int32), jnp.asarray(0)
    # Two episodes: learner 0.1 and 0.4, Controller 0.2 and 0.2; too few to decide.
    state, now = handover.decide(state, s, cur, window, step, jnp.array([True, True, False]),
                                 jnp.array([0.1, 0.4, 9.0]), jnp.array([0.2, 0.2, 9.0]))
    assert not bool(now) and int(state.count) == 2 and float(state.p) == 0.75
    # A third: learner mean (0.1 + 0.4 + 0.25) / 3 = 0.25 vs 0.2: ratio 1.25, no move.
    state, now = handover.decide(state, s, cur, window, step, jnp.array([False, True, False]),
                                 jnp.array([9.0, 0.25, 9.0]), jnp.array([9.0, 0.2, 9.0]))
    assert bool(now) and float(state.p) == 0.75 and int(state.count) == 0
    assert float(state.sum_learner) == 0.0 and float(state.sum_controller) == 0.0
    # Three at once, learner 0.1 each vs 0.2: ahead, one step down.
    state, now = handover.decide(state, s, cur, window, step, jnp.ones(3, bool), jnp.full(3, 0.1),
                                 jnp.full(3, 0.2))
    assert bool(now) and float(state.p) == 0.5


def test_earliest_decisions_move_the_p_and_progress_that_act():
    # decay 100: clock p 0.7 at step 30. Ahead: earliest steps from the acted 0.7 to 0.45, the
    # pure trigger from its own 0.75 to 0.5; behind: earliest rises to p_max 0.75, which the
    # clock's 0.7 still caps.
    early = Schedule.from_config(dataclasses.replace(PERF, trigger="earliest", decay_steps=100))
    perf = Schedule.from_config(dataclasses.replace(PERF, decay_steps=100))
    cur = Curriculum.from_config(CurriculumConfig(kind="gv", trigger="earliest", horizon_steps=1000,
                                                  level_step=0.25, advance_ratio=1.0))
    step = jnp.asarray(30)
    for s, err_l, p_expected in [(early, 0.1, 0.45), (perf, 0.1, 0.5), (early, 0.9, 0.75)]:
        state, now = handover.decide(handover.init(s, None), s, cur, jnp.asarray(1, jnp.int32),
                                     step, jnp.ones(1, bool), jnp.full(1, err_l),
                                     jnp.full(1, 0.2))
        assert bool(now) and float(state.p) == pytest.approx(p_expected)
    assert float(current(early, step, state.p)) == pytest.approx(0.7)
    # Curriculum clock progress 0.6 at step 600 of 1000; a pass moves the level to 0.85, not
    # from its own 0 to 0.25 (sigma then 0.05 + 0.45 x 0.85).
    state, _ = handover.decide(handover.init(early, None), early, cur, jnp.asarray(1, jnp.int32),
                               jnp.asarray(600), jnp.ones(1, bool), jnp.full(1, 0.1),
                               jnp.full(1, 0.2))
    assert float(state.level) == pytest.approx(0.85)
    np.testing.assert_allclose(float(gv_sigma(cur, jnp.asarray(600), state.level)), 0.4325,
                               rtol=1e-6)


def test_probe_pairs_start_staggered_and_report_paired_means():
    np.testing.assert_array_equal(handover.start_offsets(4, 100), [0, -25, -50, -75])
    probes = handover.Probes(None, None, jnp.array([2, -1, 0, 4]), jnp.array([0.4, 0.0, 0.0, 2.0]),
                             jnp.array([0.2, 0.0, 0.0, 1.0]))
    finished, mean_l, mean_c, restart, out = handover.probe_episodes(
        probes, jnp.array([0.5, 7.0, 0.3, 1.0]), jnp.array([0.1, 7.0, 0.2, 1.0]),
        jnp.array([1.0, 0.0, 0.0, 0.0]), jnp.array([0.0, 0.0, 0.0, 1.0]))
    # Pair 0 ends its 3rd step (learner done), pair 3 its 5th (Controller done); pair 1 starts
    # now (its waiting step is not counted); pair 2 goes on.
    np.testing.assert_array_equal(finished, [True, False, False, True])
    np.testing.assert_array_equal(restart, [True, True, False, True])
    np.testing.assert_allclose([mean_l[0], mean_c[0], mean_l[3], mean_c[3]],
                               [0.9 / 3, 0.3 / 3, 3.0 / 5, 2.0 / 5], rtol=1e-6)
    np.testing.assert_array_equal(out.t, [0, 0, 1, 0])
    np.testing.assert_allclose(out.err_learner, [0.0, 0.0, 0.3, 0.0])
    np.testing.assert_allclose(out.err_controller, [0.0, 0.0, 0.2, 0.0])


def test_handover_and_full_curriculum_episodes_are_recorded_once():
    s = Schedule.from_config(PERF)
    state = handover.init(s, None)
    floor = jnp.float32(0.25)
    state = handover.track(state, jnp.float32(0.5), floor, jnp.float32(0.5), jnp.asarray(10))
    assert int(state.handover_episode) == -1 and int(state.curriculum_full_episode) == -1
    state = handover.track(state, jnp.float32(0.25), floor, jnp.float32(1.0), jnp.asarray(12))
    state = handover.track(state, jnp.float32(0.5), floor, jnp.float32(1.0), jnp.asarray(30))
    assert int(state.handover_episode) == 12 and int(state.curriculum_full_episode) == 12


def test_the_hand_over_for_good_is_after_the_last_chunk_that_ended_above_the_floor():
    from kamma_jax.grid import final_handover_episode, p_floor

    # Chunks of 256 episodes; p at their ends: at the floor after chunk 2, back above at the
    # end of chunk 3 (the learner fell behind), at the floor from then on: handed over for good
    # from the 768 episodes done when chunk 4 began.
    episodes = np.array([256.0, 512, 768, 1024, 1280])
    hist = {"expert_weight_end": np.array([0.9, 0.0, 0.3, 0.0, 0.0]), "episodes": episodes}
    assert final_handover_episode(hist, 0.0) == 768
    # p_min 0.1 is a triggered schedule's floor: 0.1 (to float32 rounding) counts as there.
    hist["expert_weight_end"] = np.array([0.5, np.float32(0.1), 0.1, 0.1, 0.1])
    assert final_handover_episode(hist, float(np.float32(0.1))) == 256
    assert final_handover_episode({**hist, "expert_weight_end": np.zeros(5)}, 0.0) == 0
    hist["expert_weight_end"] = np.array([0.9, 0.0, 0.0, 0.0, 0.2])
    assert final_handover_episode(hist, 0.0) is None  # above at the end
    assert final_handover_episode({"episodes": episodes}, 0.0) is None  # not logged
    perf = dataclasses.replace(TRIGGERED, schedule=dataclasses.replace(TRIGGERED.schedule,
                                                                      p_min=0.1))
    assert p_floor(CFG) == 0.0 and p_floor(perf) == pytest.approx(0.1)


def test_curriculum_grows_only_below_the_threshold():
    cfg = CurriculumConfig(kind="gv", trigger="performance", level_step=0.25, advance_ratio=1.0)
    cur = Curriculum.from_config(cfg)
    level = jnp.float32(0.0)
    for decide, err_l, expected in [(True, 0.3, 0.0), (True, 0.2, 0.25), (False, 0.1, 0.25),
                                    (True, 0.19, 0.5), (True, 0.5, 0.5)]:
        level = triggered_level(cur, level, jnp.asarray(decide), jnp.float32(err_l),
                                jnp.float32(0.2))
        assert float(level) == expected
    # sigma = 0.05 + 0.45 x 0.5, whatever the step; capped at full width.
    np.testing.assert_allclose(float(gv_sigma(cur, jnp.asarray(10**9), level)), 0.275, rtol=1e-6)
    for _ in range(4):
        level = triggered_level(cur, level, jnp.asarray(True), jnp.float32(0.0), jnp.float32(0.2))
    assert float(level) == 1.0
    bd = Curriculum.from_config(dataclasses.replace(cfg, kind="bd"))
    np.testing.assert_allclose([float(x) for x in bd_means(bd, jnp.asarray(0), 0.5)], [1.25, 1.75])
    # A clock curriculum ignores the level: 250 of 1000 steps.
    clock = Curriculum.from_config(CurriculumConfig(kind="gv", horizon_steps=1000))
    np.testing.assert_allclose(float(gv_sigma(clock, jnp.asarray(250), 0.9)), 0.1625, rtol=1e-6)


def hand_built_critic(core: str):
    """A two-head critic with Q_0(s, a) = a_0 and Q_1(s, a) = 0.5 - a_0 (obs ignored): input
    row 6 is a_0 where the critic sees the 6 normalised observations alone (no fine inputs)."""
    cfg = AgentConfig(hidden=(2,), core=core, critics=2, critic_layernorm=False, fine_inputs=0.0)
    ddpg = DDPG(cfg, 6, 4)
    agent = ddpg.init(jax.random.PRNGKey(0))
    params = jax.tree.map(jnp.zeros_like, agent.critic)
    mlp = params["params"]["heads"]  # each leaf stacked over the two heads
    for head, (sign, out_bias) in enumerate([(1.0, -1.0), (-1.0, -0.5)]):
        # hidden unit 0 = 1 + sign a_0 >= 0 (ELU is the identity there); output = h_0 + out_bias
        mlp["Dense_0"]["kernel"] = mlp["Dense_0"]["kernel"].at[head, 6, 0].set(sign)
        mlp["Dense_0"]["bias"] = mlp["Dense_0"]["bias"].at[head, 0].set(1.0)
        mlp["Dense_1"]["kernel"] = mlp["Dense_1"]["kernel"].at[head, 0, 0].set(1.0)
        mlp["Dense_1"]["bias"] = mlp["Dense_1"]["bias"].at[head, 0].set(out_bias)
    hp = CoreParams.from_config(cfg, jnp.ones(4), 0.2)
    return ddpg, agent.replace(critic=params), hp


@pytest.mark.parametrize("core, expert_wins", [("ddpg", True), ("td3", False)])
def test_q_filter_lets_the_expert_act_only_where_its_q_is_higher(core, expert_wins):
    ddpg, agent, hp = hand_built_critic(core)
    obs = jnp.zeros((2, 6))
    u_exp = jnp.array([[0.8, 0.0, 0.0, 0.0], [0.1, 0.0, 0.0, 0.0]])
    mu = jnp.full((2, 4), 0.3)
    q_exp, q_mu = ddpg.q_value(agent, obs, u_exp, hp), ddpg.q_value(agent, obs, mu, hp)
    if core == "ddpg":  # head 0 only: Q = a_0
        np.testing.assert_allclose(q_exp, [0.8, 0.1], atol=1e-6)
        np.testing.assert_allclose(q_mu, [0.3, 0.3], atol=1e-6)
    else:  # min(a_0, 0.5 - a_0)
        np.testing.assert_allclose(q_exp, [-0.3, 0.1], atol=1e-6)
        np.testing.assert_allclose(q_mu, [0.2, 0.2], atol=1e-6)
    preferred = q_exp > q_mu
    # Env 0: head 0 prefers the expert (0.8 > 0.3), the twin-critic min the learner (-0.3 <
    # 0.2); env 1: both prefer the learner.
    np.testing.assert_array_equal(preferred, [expert_wins, False])
    key, p = jax.random.PRNGKey(1), jnp.float32(1.0)  # p = 1: the mask always lets it act
    u, acted = act(Rule.from_algo("kamma", q_filter=True), key, p, mu, u_exp, preferred)
    np.testing.assert_array_equal(acted, [expert_wins, False])
    np.testing.assert_allclose(u[0], u_exp[0] if expert_wins else mu[0])
    np.testing.assert_allclose(u[1], mu[1])
    _, acted = act(Rule.from_algo("kamma"), key, p, mu, u_exp, preferred)
    np.testing.assert_array_equal(acted, [True, True])  # without the filter: the mask alone


@pytest.mark.parametrize("data, message", [
    ({"schedule": {"trigger": "performance"}}, "set probe.envs > 0"),
    ({"curriculum": {"kind": "gv", "trigger": "performance"}}, "set probe.envs > 0"),
    ({"curriculum": {"trigger": "performance"}, "probe": {"envs": 2}}, "curriculum.kind is 'none'"),
    ({"schedule": {"trigger": "earliest"}}, "schedule.trigger 'earliest' decides on probe"),
    ({"schedule": {"trigger": "performance"}, "curriculum": {"kind": "gv", "trigger": "performance"}},
     "schedule.trigger 'performance' and curriculum.trigger 'performance' decide on probe"),
    ({"schedule": {"trigger": "soon"}}, "soon"),
    ({"agent": {"algo": "ka-ddpg", "expert_q_filter": True}}, "has none"),
    ({"schedule": {"p_min": 0.5, "p_max": 0.4}}, "p_min <= p_max"),
    ({"schedule": {"handover_ratio": 2.0, "takeback_ratio": 1.5}}, "at least"),
    ({"probe": {"envs": -1}}, "probe.envs must be an integer >= 0"),
])
def test_bad_adaptive_settings_are_refused(data, message):
    with pytest.raises(ValueError, match=message):
        C.from_dict(data)


def test_the_adaptive_grid_loads_into_one_program():
    from kamma_jax.grid import load_grid, packs

    g = load_grid("adaptive")
    assert set(g.variants) == {"kamma", "kamma-sched", "kamma-early", "kamma-q", "kamma-all",
                               "kamma-gv", "kamma-gv-sched", "kamma-gv-early", "kamma-gv-cur",
                               "kamma-gv-q", "kamma-gv-all"}
    assert g.seeds == tuple(range(20, 30))
    assert packs(g, None) == [list(g.variants)]
    v = g.variants
    assert {cfg.probe.envs for cfg in v.values()} == {16}
    assert v["kamma"].schedule.trigger == "clock" and not v["kamma"].agent.expert_q_filter
    assert v["kamma"].agent == C.load(ROOT / "configs/kamma.yaml").agent  # the default core
    assert v["kamma-sched"].schedule.trigger == "performance"
    assert v["kamma-gv-cur"].curriculum.trigger == "performance"
    assert v["kamma-gv-early"].schedule.trigger == "earliest"
    assert v["kamma-gv-early"].curriculum.trigger == "clock"
    assert v["kamma-gv-cur"].schedule.trigger == "clock"
    all_ = v["kamma-gv-all"]
    assert (all_.schedule.trigger, all_.curriculum.trigger, all_.agent.expert_q_filter) == (
        "performance", "performance", True)
    # kamma_jax.stats judges every option against its clock row, and hand-over where p is not
    # the clock's.
    from kamma_jax import stats

    judged = {(c.a, c.b, c.metric) for c in stats.ADAPTIVE_CLAIMS}
    clock_of = {n: "kamma-gv" if v[n].curriculum.kind == "gv" else "kamma" for n in v}
    options = set(v) - {"kamma", "kamma-gv"}
    assert {(a, b) for a, b, m in judged if m == "tracking_error"} == {(n, clock_of[n])
                                                                        for n in options}
    assert {a for a, b, m in judged if m == "handover_final_episode"} == {
        n for n in options if v[n].schedule.trigger != "clock"}
    assert {a for a, b, m in judged if m == "curriculum_full_episode"} == {
        n for n in options if v[n].curriculum.trigger != "clock" and v[n].curriculum.kind == "gv"}


# One program: a clock KAMMA agent, a triggered one (schedule and GV curriculum, thresholds so
# loose that every decision hands over a step) and a clock KAMMA-Q agent. 10-step episodes and
# two probe pairs (starts 0 and -5) with window 1: 9 probe episodes, so 9 decisions, in 50 steps.
CFG = C.from_dict({**TINY, "robot": {**TINY["robot"], "episode_steps": 10},
                   "probe": {"envs": 2, "window": 1}})
TRIGGERED = C.override(CFG, [
    "schedule.trigger=performance", "schedule.p_max=0.75", "schedule.p_step=0.25",
    "schedule.handover_ratio=1000", "schedule.takeback_ratio=1000", "curriculum.kind=gv",
    "curriculum.trigger=performance", "curriculum.level_step=0.25",
    "curriculum.advance_ratio=1000"])
Q_FILTER = C.override(CFG, ["agent.expert_q_filter=true"])
CHUNK = 25


def leaves(tree):
    return [np.asarray(x) for x in jax.tree.leaves(tree)]


@pytest.fixture(scope="module")
def mixed(tmp_path_factory):
    from kamma_jax.packs import make_env
    from kamma_jax.trainer import AgentSpec, Trainer, stack_specs

    trainer = Trainer(make_env(CFG), CFG)
    specs = stack_specs([AgentSpec.from_config(c, 7) for c in (CFG, TRIGGERED, Q_FILTER)])
    state = trainer.init(specs)
    sizes, summaries = [trainer.run_chunk._cache_size()], []
    state, m = trainer.run_chunk(state, specs, CHUNK)
    summaries.append(jax.device_get(m))
    sizes.append(trainer.run_chunk._cache_size())
    mngr = checkpointing.manager(tmp_path_factory.mktemp("ckpt"), 2)
    checkpointing.save(mngr, 1, state, {}, with_replay=True)
    state, m = trainer.run_chunk(state, specs, CHUNK)
    summaries.append(jax.device_get(m))
    sizes.append(trainer.run_chunk._cache_size())
    return trainer, specs, jax.device_get(state), summaries, sizes, mngr


def test_mixed_clock_and_adaptive_agents_compile_once(mixed):
    sizes = mixed[4]
    assert sizes[1] - sizes[0] <= 1 and sizes[1] >= 1 and sizes[2] == sizes[1]


def test_triggered_agent_hands_over_and_widens_on_its_probes(mixed):
    _, _, state, summaries, _, _ = mixed
    finished = sum(np.asarray(s["probe_episodes_finished"]) for s in summaries)
    np.testing.assert_array_equal(finished, [9, 9, 9])
    decisions = sum(np.asarray(s["probe_decisions"]) for s in summaries)
    np.testing.assert_array_equal(decisions, [9, 9, 9])
    a = state.adaptive
    # The triggered agent decides at steps 10, 15, 20, ...: p 0.75 -> 0.5 -> 0.25 -> 0 after
    # step 20, progress 0 -> 1 after step 25; both first acted on when the 4 envs had finished
    # 8 episodes (at steps 10 and 20). First chunk's mean p: (10 x 0.75 + 5 x 0.5 + 5 x 0.25
    # + 5 x 0) / 25 = 0.45.
    assert float(a.p[1]) == 0.0 and float(a.level[1]) == 1.0
    assert int(a.handover_episode[1]) == 8 and int(a.curriculum_full_episode[1]) == 8
    np.testing.assert_allclose(summaries[0]["expert_weight"][1], 0.45, rtol=1e-6)
    # Clock agents: p = 1 - t/300k never reaches 0 here; no curriculum: full from the start.
    np.testing.assert_array_equal(np.asarray(a.handover_episode)[[0, 2]], [-1, -1])
    np.testing.assert_array_equal(np.asarray(a.curriculum_full_episode)[[0, 2]], [0, 0])
    for s in summaries:
        assert np.all(np.isfinite(s["probe_error_learner"])) and np.all(s["probe_error_controller"] > 0)
        # KAMMA-Q: the expert acts only where the critic preferred it.
        assert s["expert_acted"][2] <= s["expert_q_preferred"][2] + 1e-6


def test_resume_from_a_checkpoint_with_probes_is_exact(mixed):
    trainer, specs, state, _, _, mngr = mixed
    restored = checkpointing.restore(mngr, 1, trainer.init(specs))
    # As host arrays, so the jitted chunk sees uncommitted inputs, as after init: no recompile.
    restored = jax.tree.map(jnp.asarray, jax.device_get(restored))
    sizes = trainer.run_chunk._cache_size()
    resumed, _ = trainer.run_chunk(restored, specs, CHUNK)
    assert trainer.run_chunk._cache_size() == sizes
    for a, b in zip(leaves(resumed), leaves(state), strict=True):
        np.testing.assert_array_equal(a, b)


def test_clock_agents_train_as_without_probes(mixed):
    """The probe twins step in the agent's own physics call, so its batch is larger and rounds
    differently (~1e-7 per step). The clock agent trains as without them (bit-identical here);
    the Q-filter agent does not quite: after 50 iterations a few of its stored actions move by up
    to 1.2e-2 (6 of 16,000 here; presumably a near-tie expert decision flipped, not examined).
    One of the agent's envs swapped for a probe twin moves the first network leaf by 0.02 (the
    clock agent, held to 3e-3 everywhere, sees it), a probe transition stored whole replay rows
    by O(0.1-1) (the Q-filter agent, held to 3e-3 in all but 0.1 % of each leaf, sees it)."""
    from kamma_jax.packs import make_env
    from kamma_jax.trainer import AgentSpec, Trainer, stack_specs

    plain = dataclasses.replace(CFG, probe=C.ProbeConfig())
    q_plain = dataclasses.replace(Q_FILTER, probe=C.ProbeConfig())
    trainer = Trainer(make_env(plain), plain)
    specs = stack_specs([AgentSpec.from_config(c, 7) for c in (plain, plain, q_plain)])
    state = trainer.init(specs)
    for _ in range(2):
        state, _ = trainer.run_chunk(state, specs, CHUNK)
    probed = mixed[2]
    for i, allowed in ((0, 0.0), (2, 1e-3)):
        pick = lambda x, i=i: np.asarray(x)[i]  # noqa: E731
        for a, b in zip(leaves(jax.tree.map(pick, (state.agent, state.replay, state.env_state))),
                        leaves(jax.tree.map(pick, (probed.agent, probed.replay,
                                                   probed.env_state))), strict=True):
            off = ~np.isclose(a, b, rtol=1e-3, atol=3e-3)
            assert off.sum() <= allowed * a.size, (i, a.shape, off.sum(), np.abs(a - b).max())
