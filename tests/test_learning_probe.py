"""The learners must solve a task whose optimum is known: the point-mass probe of envs/probe.py.

DDPG on the SPEC §5 core (gamma 0.999, no normalisation or scaling) and KAMMA on the project's
default robust core (TD3, LayerNorm, obs normalisation, reward x 0.1, bounded target, pre-activation
penalty) train side by side in one compiled program, with small networks, batches and env counts,
and must end within TOL of the deadbeat torque T* = v_cmd - 0.2 v on a grid of states where the
expert is at least 0.5 N m off. A third agent in the same program has its critic target's reward
term negated, y = -r + gamma Q' (the critic then learns minus the return): trained the same way it
must fail the same check, so the check catches a regression in the learning signal.

The compiled program's network inputs are the project default's (fine inputs beside the
normalised observation: `agent.fine_inputs` fixes the program), so the SPEC-core agent has SPEC
§5's hyperparameters on them; the default core's CAPS temporal term is compiled in, at weight 0
for the SPEC core. Measured worst grid errors after 2000 iterations on normalised
inputs alone, seeds 20 / 21 / 22, all four learner-core pairs: DDPG-SPEC 0.15 / 0.09 / 0.10,
KAMMA-SPEC 0.09 / 0.08 / 0.10, DDPG-default 0.07 / 0.09 / 0.11, KAMMA-default 0.11 / 0.09 /
0.12 N m; the flipped agent 2.5 N m. With fine inputs (2-core CPU, 2026-12-18), seed 20:
DDPG-SPEC 0.12, KAMMA-default 0.13, flipped 2.5 N m; with CAPS temporal 1 on the default core
as well (the default since 2026-12-18, same day): 0.12, 0.20, 2.5 N m (the term pulls mu(s) and
mu(s') together while the deadbeat torque changes from s to s').
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from kamma_jax import config as C
from kamma_jax.envs.probe import ProbeEnv
from kamma_jax.trainer import AgentSpec, Trainer, TrainState, stack_specs

PROBE = {
    "agent": {"hidden": [64, 64], "batch_size": 128, "replay_capacity": 20_000,
              "learning_starts": 256, "updates_per_step": 4, "critics": 2},
    # One torque for all four wheels, so the optimum is one action (in 4D any split of the mean
    # torque is optimal). It puts the slot mask on the path: with the critic evaluated on the
    # actor's unmasked slots (the core before 69caca4) both agents ended 1.6 and 2.4 N m off (w = 1).
    # The probe's rewards are <= 0: no bonus, so the robust core's bounded target is Q <= 0.
    "task": {"action_dim": 1, "bonus": 0.0},
    "schedule": {"decay_steps": 4000},  # the expert hands over within the first 250 iterations
    "train": {"num_envs": 16},
}
SPEC_CORE = {"core": "ddpg", "gamma": 0.999, "critic_layernorm": False, "obs_norm": False,
             "reward_scale": 1.0, "q_bound": False, "actor_preact_penalty": 0.0,
             "smooth_temporal": 0.0}
"""SPEC §5 / configs/thesis; the other agents run the project's default (robust) core."""
ITERATIONS, CHUNK = 2000, 500
TOL = 0.3
"""Largest allowed |mean wheel torque - T*| over the grid, N m (a tenth of the torque range)."""
AGENTS = (("ddpg", SPEC_CORE), ("kamma", {}))
"""Each learner once and each core once (all four pairs learn it, see above, in twice the time)."""
NAMES = ("ddpg, SPEC core", "kamma, default core")

# States like the probe's resets (a_v = 0): v_cmd in [1, 2], v in [0, 2.5] m/s.
V_CMD, V = (g.ravel() for g in np.meshgrid(np.linspace(1.0, 2.0, 5), np.linspace(0.0, 2.5, 6)))
# By hand from the probe's defaults: a = 1 - 8 x 0.1 = 0.2, b = 10 x 0.1 = 1, T* = (v_cmd - a v) / b;
# the expert is e_v / (2 b) clipped at 0, with e_v = v_cmd - v.
T_STAR = V_CMD - 0.2 * V
T_EXPERT = np.maximum(0.0, (V_CMD - V) / 2)
GRID_OBS = jnp.asarray(np.stack([V_CMD, 0 * V, V_CMD - V, 0 * V, 0 * V, 0 * V], -1), jnp.float32)


def spec(algo: str, core: dict) -> AgentSpec:
    cfg = C.from_dict({**PROBE, "agent": {**PROBE["agent"], "algo": algo, **core}})
    return AgentSpec.from_config(cfg, cfg.train.seed)


def mean_torques(env: ProbeEnv, trainer: Trainer, policies, specs) -> np.ndarray:
    """(agents, grid) mean wheel torque of each agent's deterministic policy."""
    def one(policy, s):
        act = jax.vmap(lambda o: trainer.deterministic_action(policy, s, o))(GRID_OBS)
        return env.torques(act).mean(-1)
    return np.asarray(jax.vmap(one)(policies, specs))


def train(trainer: Trainer, state: TrainState, specs: AgentSpec) -> TrainState:
    """ITERATIONS of training from `state`, the chunk compiled at XLA's default LLVM level (3):
    tests/conftest.py compiles the suite at -O0, under which these iterations took 711 s of the
    suite's time against 196 s (2026-12-22)."""
    chunk = trainer.run_chunk.lower(state, specs, CHUNK).compile(
        compiler_options={"xla_backend_optimization_level": 3})
    for _ in range(ITERATIONS // CHUNK):
        state, _ = chunk(state, specs)
    return state


@pytest.fixture(scope="module")
def learned() -> tuple[np.ndarray, np.ndarray]:
    """Grid torques (agents, grid) of the AGENTS and the flipped agent before and after training."""
    env = ProbeEnv()
    trainer = Trainer(env, C.from_dict(PROBE))
    flipped = spec("ddpg", SPEC_CORE)
    flipped = flipped.replace(core=flipped.core.replace(reward_scale=-flipped.core.reward_scale))
    specs = stack_specs([spec(a, core) for a, core in AGENTS] + [flipped])
    state = trainer.init(specs)
    before = mean_torques(env, trainer, state.agent.policy_params, specs)
    return before, mean_torques(env, trainer, train(trainer, state, specs).agent.policy_params,
                                specs)


def worst_error(torques: np.ndarray) -> np.ndarray:
    return np.abs(torques - T_STAR).max(axis=-1)


def test_probe_optimum_and_expert_by_hand():
    env = ProbeEnv()
    state = env.reset_to(jax.random.PRNGKey(0), jnp.array([1.5, 0.0]))
    v0 = float(state.info["speed"])
    # T* = 1.5 - 0.2 v0 on every wheel lands exactly on the command: reward 0.
    t = 1.5 - 0.2 * v0
    nxt = env.step(state, jnp.full(4, 2 * t / 3 - 1))
    assert float(nxt.info["speed"]) == pytest.approx(1.5, abs=1e-5)
    assert float(nxt.reward) == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(nxt.obs, [1.5, 0, 0, 0, (1.5 - v0) / 0.1, 0], atol=1e-4)
    # The expert alone settles at v = 0.5 v_cmd / (1.5 - a) = 1.5 / 2.6 (v' = 0.2 v + (1.5 - v) / 2).
    for _ in range(30):
        state = env.step(state, env.expert_action(state.obs))
    assert float(state.info["speed"]) == pytest.approx(1.5 / 2.6, abs=1e-4)
    assert float(state.info["truncation"]) == 1.0 and float(state.done) == 1.0


def test_the_tolerance_is_meaningful(learned):
    # The expert fails it at every grid state, and every untrained actor somewhere.
    assert np.abs(T_EXPERT - T_STAR).min() >= 0.5 > TOL
    env = ProbeEnv()
    expert = np.asarray(env.torques(jax.vmap(env.expert_action)(GRID_OBS))).mean(-1)
    np.testing.assert_allclose(expert, T_EXPERT, atol=1e-5)
    before, _ = learned
    assert (worst_error(before) > TOL).all()


def test_ddpg_and_kamma_learn_the_deadbeat_torque(learned):
    _, after = learned
    errors = worst_error(after[:len(AGENTS)])
    assert (errors < TOL).all(), dict(zip(NAMES, errors.round(3), strict=True))


def test_a_flipped_critic_target_fails_the_check(learned):
    _, after = learned
    assert worst_error(after[-1]) > TOL


@pytest.fixture(scope="module")
def learned_n_step() -> np.ndarray:
    """Grid torques (seeds, grid) of KAMMA on the default core with 3-step returns (a compiled
    program of its own: n fixes the sampler's shapes), seeds 20, 21, 22. Measured worst grid
    errors 0.18 / 0.11 / 0.12 N m on normalised inputs alone (2-core CPU, 2026-12-15), 0.13 /
    0.12 / 0.17 with fine inputs, 0.21 / 0.14 / 0.16 with fine inputs and CAPS temporal 1 (both
2026-12-18)."""
    env = ProbeEnv()
    cfg = C.from_dict({**PROBE, "agent": {**PROBE["agent"], "algo": "kamma", "n_step": 3}})
    trainer = Trainer(env, cfg)
    specs = stack_specs([AgentSpec.from_config(cfg, s) for s in (20, 21, 22)])
    state = train(trainer, trainer.init(specs), specs)
    return mean_torques(env, trainer, state.agent.policy_params, specs)


def test_kamma_with_n_step_returns_learns_the_deadbeat_torque(learned_n_step):
    errors = worst_error(learned_n_step)
    assert (errors < TOL).all(), errors.round(3)
