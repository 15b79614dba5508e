"""Domain randomisation against numbers derived by hand: draws, and what each drawn field does."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from kamma_jax.envs import Randomization, RobotParams, SkidSteerEnv, TaskParams, action_to_torques
from kamma_jax.envs.randomization import RANGES

P = RobotParams()
G = 9.81
STEPS = 20
T = 0.1 * np.arange(1, STEPS + 1)
NOMINAL = {**{name: 1.0 for name in RANGES}, "noise_v": 0.0, "noise_omega": 0.0, "latency": 0.0}
# One batch, one compile: (fixed draw or None for the key's own draw, reset key, action schedule).
ROWS = {
    "nominal": ({}, 0, "full"),
    "mass x2": ({"mass_scale": 2.0}, 0, "full"),
    "gain 0.5": ({"torque_gain": 0.5}, 0, "full"),
    "latency": ({"latency": 1.0}, 0, "varying"),
    "nominal varying": ({}, 0, "varying"),
    "sliding": ({"friction_scale": 0.03 / P.friction}, 0, "full"),
    "light wheels": ({"inertia_scale": 0.5, "damping_scale": 2.0, "noise_v": 0.05, "noise_omega": 0.05},
                     0, "full"),
    "draw A": (None, 11, "full"),
    "draw A again": (None, 11, "full"),
    "draw B": (None, 12, "full"),
}
ROW = {name: i for i, name in enumerate(ROWS)}


def analytic_speed(t: np.ndarray, torque: float = 3.0, mass: float = P.mass, inertia: float = P.wheel_inertia,
                   damping: float = P.wheel_damping) -> np.ndarray:
    """v(t) from rest: m_eff v' = 4 tau / R - (4 c / R^2) v with m_eff = m + 4 j / R^2."""
    r = P.wheel_radius
    m_eff, k = mass + 4 * inertia / r**2, 4 * damping / r**2
    return 4 * torque / r / k * (1 - np.exp(-k * t / m_eff))


def varying_action(t: int) -> np.ndarray:
    """A different action at every step and wheel, so a one-step shift is visible."""
    return np.sin(0.9 * t + np.arange(4)).astype(np.float32)


@pytest.fixture(scope="module")
def run(dr_env, dr_step):
    """STEPS control steps of every row of ROWS from rest at heading 0.3 rad, command 1.5 m/s."""
    keys = jnp.stack([jax.random.PRNGKey(k) for _, k, _ in ROWS.values()])
    reset = jax.jit(jax.vmap(dr_env.reset_at, in_axes=(0, None, None)))
    state = reset(keys, jnp.array([1.5, 0.0]), jnp.float32(0.3))
    draws = {k: np.array(v) for k, v in state.info["randomization"].items()}
    for i, (fixed, _, _) in enumerate(ROWS.values()):
        for k in draws if fixed is not None else ():
            draws[k][i] = fixed.get(k, NOMINAL[k])
    state = state.replace(info={**state.info, "randomization": {k: jnp.asarray(v) for k, v in draws.items()}})
    out = {k: [] for k in ("speed", "yaw_rate", "obs", "ctrl", "torques", "qvel")}
    for t in range(STEPS):
        action = np.stack([np.ones(4, np.float32) if kind == "full" else varying_action(t)
                           for _, _, kind in ROWS.values()])
        state = dr_step(state, jnp.asarray(action))
        for k in ("speed", "yaw_rate", "torques"):
            out[k].append(state.info[k])
        out["obs"].append(state.obs)
        out["ctrl"].append(state.pipeline_state.ctrl)
        out["qvel"].append(state.pipeline_state.qvel)
    return {k: np.asarray(jnp.stack(v)) for k, v in out.items()}


def test_draws_lie_in_their_ranges_and_spread_over_them(dr_env):
    r = dr_env.randomization
    keys = jax.random.split(jax.random.PRNGKey(3), 512)
    reset = jax.jit(jax.vmap(dr_env.reset_to, in_axes=(0, None)))
    draws = reset(keys, jnp.array([1.5, 0.0])).info["randomization"]
    for name in RANGES:
        low, high = getattr(r, name)
        x = np.asarray(draws[name])
        assert np.all((x >= low) & (x <= high)), name
        # 512 uniform draws: P(none in the lowest or highest 5 %) = 0.95^512 ~ 4e-12.
        assert x.min() < low + 0.05 * (high - low) and x.max() > high - 0.05 * (high - low), name
    latency = np.asarray(draws["latency"])
    assert set(np.unique(latency)) == {0.0, 1.0}
    assert abs(latency.mean() - r.latency_prob) < 0.08  # 4 binomial standard deviations
    again = reset(keys, jnp.array([1.5, 0.0])).info["randomization"]
    for name in draws:  # a pure function of the reset key
        np.testing.assert_array_equal(draws[name], again[name])


def test_same_key_same_physics_and_a_draw_changes_the_trajectory(run):
    a, again, b = ROW["draw A"], ROW["draw A again"], ROW["draw B"]
    np.testing.assert_array_equal(run["qvel"][:, a], run["qvel"][:, again])
    # Two draws of the default ranges: speeds after 2 s differ by about 1 % (here 0.01 m/s).
    assert np.max(np.abs(run["speed"][:, a] - run["speed"][:, b])) > 2e-3
    assert np.max(np.abs(run["speed"][:, a] - run["speed"][:, ROW["nominal"]])) > 2e-3


def test_nominal_draw_gives_the_nominal_robot(run):
    np.testing.assert_allclose(run["speed"][5:, ROW["nominal"]], analytic_speed(T[5:]), rtol=0.02)
    np.testing.assert_array_equal(run["ctrl"][:, ROW["nominal"]], 3.0)


def test_doubled_chassis_mass_gives_the_effective_mass_of_294_kg(run):
    # Doubling the 23 kg chassis (wheels and armature unchanged): m_eff = 48 + 4 j / R^2 = 294.27 kg
    # against 271.27 kg, so the initial acceleration falls by 271.27 / 294.27 = 0.922, not 0.5 (and
    # not 0.916, which doubling the wheel bodies as well would give).
    r = P.wheel_radius
    m_eff = 2 * (P.mass - 4 * P.wheel_mass) + 4 * P.wheel_mass + 4 * P.wheel_inertia / r**2
    np.testing.assert_allclose(m_eff, 294.27, atol=0.01)
    heavy = analytic_speed(T, mass=2 * P.mass - 4 * P.wheel_mass)
    np.testing.assert_allclose(heavy[0] / analytic_speed(T)[0], 0.922, atol=1e-3)
    ratio = run["speed"][5:, ROW["mass x2"]] / run["speed"][5:, ROW["nominal"]]
    np.testing.assert_allclose(ratio, heavy[5:] / analytic_speed(T[5:]), rtol=2e-3)
    np.testing.assert_allclose(run["speed"][5:, ROW["mass x2"]], heavy[5:], rtol=0.02)


def test_torque_gain_half_halves_the_acceleration(run):
    # v(t) is linear in the wheel force, so g = 0.5 at full torque gives half the speed throughout.
    np.testing.assert_array_equal(run["ctrl"][:, ROW["gain 0.5"]], 1.5)
    np.testing.assert_array_equal(run["torques"][:, ROW["gain 0.5"]], 3.0)  # commanded, not applied
    ratio = run["speed"][3:, ROW["gain 0.5"]] / run["speed"][3:, ROW["nominal"]]
    np.testing.assert_allclose(ratio, 0.5, rtol=5e-3)


def test_latency_delays_the_response_by_exactly_one_control_step(run):
    late, now = ROW["latency"], ROW["nominal varying"]
    commanded = np.stack([np.asarray(action_to_torques(jnp.asarray(varying_action(t)), P))
                          for t in range(STEPS)])
    np.testing.assert_array_equal(run["torques"][:, late], commanded)
    np.testing.assert_array_equal(run["ctrl"][0, late], 0.0)  # nothing applied before a command
    np.testing.assert_array_equal(run["ctrl"][1:, late], commanded[:-1])
    np.testing.assert_array_equal(run["ctrl"][:, now], commanded)
    # The late robot sits still for the first step, then repeats the prompt one's speeds a step later.
    assert abs(run["speed"][0, late]) < 1e-4
    np.testing.assert_allclose(run["speed"][1:, late], run["speed"][:-1, now], atol=1e-3)
    assert np.max(np.abs(run["speed"][1:, late] - run["speed"][1:, now])) > 0.01


def test_friction_scale_reaches_the_contact(run):
    # mu = 0.03 makes the tyres slide at full torque: a = mu g (see test_env's sliding test).
    np.testing.assert_allclose(run["speed"][-1, ROW["sliding"]], 0.03 * G * T[-1], rtol=1e-3)


def test_wheel_inertia_and_damping_scales_match_analytic(run):
    # j = 0.425 and c = 0.08: m_eff = 25 + 4 0.425 / R^2 = 148.1 kg, k = 4 0.08 / R^2 = 23.2 N s/m.
    expected = analytic_speed(T, inertia=0.5 * P.wheel_inertia, damping=2 * P.wheel_damping)
    np.testing.assert_allclose(run["speed"][5:, ROW["light wheels"]], expected[5:], rtol=0.02)


def test_observation_noise_std_is_the_drawn_one(run):
    noisy, quiet = ROW["light wheels"], ROW["nominal"]
    dev_v = run["obs"][:, :, 2] - (1.5 - run["speed"])
    dev_w = run["obs"][:, :, 3] - (0.0 - run["yaw_rate"])
    np.testing.assert_allclose(dev_v[:, quiet], 0.0, atol=1e-6)
    # 20 samples of N(0, 0.05^2): the sample std lies in [0.03, 0.07] with probability > 0.999.
    assert 0.03 < dev_v[:, noisy].std() < 0.07 and 0.03 < dev_w[:, noisy].std() < 0.07


def test_disabled_randomization_is_the_nominal_program(env):
    """Off (whatever its ranges) traces to the very program of `randomization=None`: bit for bit."""
    off = SkidSteerEnv(RobotParams(), TaskParams(action_dim=4),
                       Randomization(enabled=False, mass_scale=(2.0, 3.0), latency_prob=1.0))
    key, cmd = jax.random.PRNGKey(5), jnp.array([1.2, 0.0])
    a, b = env.reset_to(key, cmd), off.reset_to(key, cmd)
    assert "randomization" not in a.info and "randomization" not in b.info
    jax.tree.map(np.testing.assert_array_equal, a, b)
    step_a, step_b = (jax.make_jaxpr(e.step)(a, jnp.zeros(4)) for e in (env, off))
    assert str(step_a) == str(step_b)
    jax.tree.map(np.testing.assert_array_equal, step_a.consts, step_b.consts)


@pytest.mark.parametrize("field, value, message", [
    ("mass_scale", (1.2, 0.8), "must not exceed"), ("mass_scale", (0.0, 1.0), "positive"),
    ("friction_scale", (-0.1, 1.0), "positive"), ("inertia_scale", (1.0,), "pair"),
    ("torque_gain", (0.0, 0.0), "positive"), ("damping_scale", (-0.5, 1.0), ">= 0"),
    ("noise_v", (-0.01, 0.0), ">= 0"), ("noise_omega", (0.0, float("inf")), "pair"),
    ("latency_prob", 1.5, r"\[0, 1\]"), ("enabled", 1, "true or false"),
])
def test_invalid_ranges_name_the_field(field, value, message):
    with pytest.raises(ValueError, match=rf"randomization\.{field}.*{message}"):
        Randomization(**{field: value})


def test_config_section_reaches_the_env():
    from kamma_jax import config as C
    from kamma_jax.packs import make_env

    cfg = C.from_dict({"randomization": {"enabled": True, "mass_scale": [0.9, 1.1]}})
    assert cfg.randomization.mass_scale == (0.9, 1.1) and cfg.randomization.enabled
    assert make_env(cfg).randomization == cfg.randomization
    assert not C.from_dict({}).randomization.enabled
    with pytest.raises(ValueError, match=r"randomization\.mass_scale"):
        C.from_dict({"randomization": {"mass_scale": [1.1, 0.9]}})
