"""The robot's physics and task against numbers derived by hand (SPEC §2–§4)."""

from __future__ import annotations

import math

import brax.envs
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from kamma_jax.envs import (
    ENV_NAME,
    RobotParams,
    TaskParams,
    action_to_torques,
    expert_torques,
    full_torque_speeds,
    torques_to_action,
)
from kamma_jax.envs.skid_steer import reward_terms

P = RobotParams()


def analytic_speed(torque: float, t: np.ndarray, p: RobotParams = P) -> np.ndarray:
    """v(t) from rest: m_eff v' = 4 tau / R - (4 c / R^2) v, m_eff = m + 4 j / R^2."""
    force = 4 * torque / p.wheel_radius
    m_eff = p.mass + 4 * p.wheel_inertia / p.wheel_radius**2
    k = 4 * p.wheel_damping / p.wheel_radius**2
    return force / k * (1 - np.exp(-k * t / m_eff))


def rollout(env, reset_to, step, action, n, command=(1.5, 0.0), key=0):
    state = reset_to(jax.random.PRNGKey(key), jnp.array(command))
    states = []
    for _ in range(n):
        state = step(state, action)
        states.append(state)
    return states


def test_acceleration_matches_analytic_within_2_percent(env, env_reset_to, env_step):
    # 1.5 N m on every wheel is brax action 0 on the [0, 3] N m range.
    states = rollout(env, env_reset_to, env_step, jnp.zeros(4), 20)
    speeds = np.array([float(s.info["speed"]) for s in states])
    t = 0.1 * np.arange(1, 21)
    expected = analytic_speed(1.5, t)
    # The lossless figure of SPEC §2: 0.188 m/s^2, i.e. 0.376 m/s after 2 s; losses lower it.
    assert expected[-1] < 0.376 and expected[-1] > 0.36
    np.testing.assert_allclose(speeds[4:], expected[4:], rtol=0.02)
    accel = (speeds[-1] - speeds[9]) / 1.0
    np.testing.assert_allclose(accel, (expected[-1] - expected[9]) / 1.0, rtol=0.02)


def test_full_torque_speeds_match_analytic(env):
    speeds = np.asarray(jax.jit(lambda: full_torque_speeds(env))())
    t = 0.1 * np.arange(1, 101)
    np.testing.assert_allclose(speeds[5:], analytic_speed(3.0, t)[5:], rtol=0.02)


def test_equal_torques_drive_straight(env, env_reset_to, env_step):
    states = rollout(env, env_reset_to, env_step, jnp.full(4, 0.5, jnp.float32), 30, key=3)
    yaw = np.array([float(s.info["yaw_rate"]) for s in states])
    start = np.asarray(env_reset_to(jax.random.PRNGKey(3), jnp.array([1.5, 0.0])).pipeline_state.qpos)
    end = np.asarray(states[-1].pipeline_state.qpos)
    travelled = end[:2] - start[:2]
    heading = 2 * math.atan2(start[6], start[3])
    lateral = -math.sin(heading) * travelled[0] + math.cos(heading) * travelled[1]
    assert np.max(np.abs(yaw)) < 1e-3  # rad/s
    assert abs(lateral) < 1e-3 * np.linalg.norm(travelled) + 1e-4  # < 1 mm per m travelled


def test_sliding_wheels_accelerate_at_mu_g_at_every_heading():
    """Elliptic friction cone: once the wheels slide, traction is mu m g whatever the heading.

    mu = 0.03: each wheel carries m g / 4 = 61.3 N and can pass at most mu 61.3 N x R = 0.216 N m
    to the floor, so 3 N m spins it up and the tyre slides. The chassis then feels the full
    Coulomb force mu m g (the armature only spins the wheels), a = mu g = 0.2943 m/s^2, v(2 s) =
    0.5886 m/s, and four equal forces give no yaw. A pyramidal cone gives 0.40-0.58 m/s and up to
    0.2 rad/s of yaw over these headings (envs/PHYSICS.md).
    """
    from kamma_jax.envs import SkidSteerEnv

    mu, g = 0.03, 9.81
    env = SkidSteerEnv(RobotParams(friction=mu), TaskParams(action_dim=4))
    headings = jnp.deg2rad(jnp.array([0.0, 20.0, 45.0, 70.0, 90.0]))
    cmd = jnp.array([1.5, 0.0])
    state = jax.jit(jax.vmap(lambda h: env.reset_at(jax.random.PRNGKey(0), cmd, h)))(headings)
    step = jax.jit(jax.vmap(env.step))
    full = jnp.ones((len(headings), 4))
    speeds, yaw = [], []
    for _ in range(20):
        state = step(state, full)
        speeds.append(np.asarray(state.info["speed"]))
        yaw.append(np.asarray(state.info["yaw_rate"]))
    speeds, yaw = np.array(speeds), np.array(yaw)
    t = 0.1 * np.arange(1, 21)
    np.testing.assert_allclose(speeds, np.broadcast_to(mu * g * t[:, None], speeds.shape), atol=2e-3)
    np.testing.assert_allclose(speeds[-1], mu * g * 2.0, rtol=1e-3)
    assert np.ptp(speeds[-1]) < 1e-4  # m/s across headings
    assert np.max(np.abs(yaw)) < 1e-4  # rad/s
    # The tyres really slide: j w' = tau - mu (m g / 4) R - c w, so w(t) = (tau - mu m g R / 4) / c
    # (1 - exp(-c t / j)) and the rim runs at w R = 0.734 m/s after 2 s, ahead of the chassis.
    drive = 3.0 - mu * P.mass * g / 4 * P.wheel_radius
    rim = drive / P.wheel_damping * (1 - math.exp(-P.wheel_damping * 2.0 / P.wheel_inertia)) * P.wheel_radius
    np.testing.assert_allclose(np.asarray(state.pipeline_state.qvel[:, 6:]) * P.wheel_radius, rim, rtol=0.01)
    assert rim > speeds[-1].max() + 0.1


@pytest.mark.parametrize("action, torques", [
    ([1.0], [3, 3, 3, 3]), ([-1.0], [0, 0, 0, 0]), ([0.0], [1.5, 1.5, 1.5, 1.5]),
    ([-1.0, 1.0], [0, 0, 3, 3]), ([0.5, 0.0], [2.25, 2.25, 1.5, 1.5]),
    ([-1.0, -0.5, 0.5, 1.0], [0, 0.75, 2.25, 3]), ([2.0, -3.0, 0.0, 0.0], [3, 0, 1.5, 1.5]),
])
def test_action_mappings(action, torques):
    np.testing.assert_allclose(action_to_torques(jnp.array(action), P), torques, atol=1e-6)


def test_torques_to_action_inverts_representable_torques():
    np.testing.assert_allclose(torques_to_action(jnp.array([0.0, 0, 3, 3]), P, 2), [-1, 1])
    np.testing.assert_allclose(torques_to_action(jnp.array([2.25] * 4), P, 1), [0.5])
    np.testing.assert_allclose(torques_to_action(jnp.array([0, 0.75, 2.25, 3]), P, 4),
                               [-1, -0.5, 0.5, 1], atol=1e-6)


def test_reward_on_hand_built_state():
    task = TaskParams()
    terms = reward_terms(jnp.float32(0.1), jnp.float32(0.02), jnp.float32(0.5),
                         jnp.float32(0.1), jnp.array([1.0, 1.0, 2.0, 2.0]), task)
    # -25 (0.01 + 5 * 0.0004) = -0.3; -0.02 (0.25 + 0.01) = -0.0052; -0.09 * 10 = -0.9; no bonus.
    np.testing.assert_allclose(float(terms["reward_track"]), -0.3, rtol=1e-5)
    np.testing.assert_allclose(float(terms["reward_acc"]), -0.0052, rtol=1e-5)
    np.testing.assert_allclose(float(terms["reward_torque"]), -0.9, rtol=1e-5)
    assert float(terms["reward_bonus"]) == 0.0
    inside = reward_terms(jnp.float32(0.005), jnp.float32(-0.009), jnp.float32(0.0),
                          jnp.float32(0.0), jnp.zeros(4), task)
    np.testing.assert_allclose(float(inside["reward_bonus"]), 0.2)
    np.testing.assert_allclose(float(sum(inside.values())),
                               0.2 - 25 * (0.005**2 + 5 * 0.009**2), rtol=1e-5)


def test_step_reward_is_sum_of_terms(env, env_reset_to, env_step):
    state = rollout(env, env_reset_to, env_step, jnp.zeros(4), 3)[-1]
    terms = sum(float(state.metrics[k]) for k in
                ("reward_track", "reward_acc", "reward_torque", "reward_bonus"))
    np.testing.assert_allclose(float(state.reward), terms, rtol=1e-5)
    # Observation layout: e_v = v_cmd - v with no noise.
    np.testing.assert_allclose(float(state.obs[2]), 1.5 - float(state.info["speed"]), rtol=1e-5)


def test_expert_on_hand_computed_errors():
    task = TaskParams()
    obs = jnp.array([1.5, 0.0, 0.2, 0.1, 0.0, 0.0])
    # drive = 0.035 * 25 * 0.2 / 0.1 = 1.75; turn = 0.665 * 1.05 * 0.1 / 0.1 = 0.69825
    np.testing.assert_allclose(expert_torques(obs, P, task),
                               [1.05175, 1.05175, 2.44825, 2.44825], rtol=1e-5)
    big = jnp.array([[1.5, 0, 1.0, 0, 0, 0], [1.5, 0, -0.5, 0, 0, 0]])
    np.testing.assert_allclose(expert_torques(big, P, task), [[3.0] * 4, [0.0] * 4])


def test_reset_is_deterministic_by_key(env_reset_to):
    a = env_reset_to(jax.random.PRNGKey(7), jnp.array([1.2, 0.0]))
    b = env_reset_to(jax.random.PRNGKey(7), jnp.array([1.2, 0.0]))
    c = env_reset_to(jax.random.PRNGKey(8), jnp.array([1.2, 0.0]))
    np.testing.assert_array_equal(a.pipeline_state.qpos, b.pipeline_state.qpos)
    assert not np.allclose(a.pipeline_state.qpos[3:7], c.pipeline_state.qpos[3:7])
    np.testing.assert_array_equal(a.pipeline_state.qvel, np.zeros(10))
    np.testing.assert_allclose(a.obs, [1.2, 0.0, 1.2, 0.0, 0.0, 0.0])


def test_vmapped_shapes_and_truncation_at_step_100(env):
    n = 3

    @jax.jit
    def run(keys):
        states = jax.vmap(env.reset)(keys)

        def body(s, _):
            s = jax.vmap(env.step)(s, jnp.zeros((n, 4)))
            return s, (s.done, s.info["truncation"], s.obs)

        return jax.lax.scan(body, states, None, length=100)[1]

    done, trunc, obs = run(jax.random.split(jax.random.PRNGKey(0), n))
    assert obs.shape == (100, n, 6)
    assert not np.any(done[:99]) and not np.any(trunc[:99])
    np.testing.assert_array_equal(done[99], np.ones(n))
    np.testing.assert_array_equal(trunc[99], np.ones(n))


def test_registered_with_brax_and_wrappable():
    env = brax.envs.get_environment(ENV_NAME, action_dim=2)
    assert (env.observation_size, env.action_size) == (6, 2)
    wrapped = brax.envs.training.wrap(env, episode_length=100)
    state = wrapped.reset(jax.random.split(jax.random.PRNGKey(0), 2))
    assert state.obs.shape == (2, 6)
    # Brax's wrappers add metrics of their own; a step must keep the pytree's structure.
    state = jax.jit(wrapped.step)(state, jnp.zeros((2, 2)))
    assert state.obs.shape == (2, 6) and "reward_track" in state.metrics


def test_observation_noise_changes_only_the_observation():
    from kamma_jax.envs import SkidSteerEnv

    noisy = SkidSteerEnv(RobotParams(), TaskParams(obs_noise_v=0.05))
    s = noisy.step(noisy.reset_to(jax.random.PRNGKey(0), jnp.array([1.5, 0.0])), jnp.zeros(4))
    assert abs(float(s.obs[2]) - (1.5 - float(s.info["speed"]))) > 1e-4
    np.testing.assert_allclose(float(s.metrics["reward_track"]),
                               -25 * (1.5 - float(s.info["speed"])) ** 2 - 125 *
                               float(s.info["yaw_rate"]) ** 2, rtol=1e-4)


def test_privileged_observation_is_the_noise_free_one():
    from kamma_jax.envs import SkidSteerEnv

    noisy = SkidSteerEnv(RobotParams(), TaskParams(obs_noise_v=0.2, obs_noise_omega=0.2))
    s0 = noisy.reset_to(jax.random.PRNGKey(1), jnp.array([1.5, 0.3]))
    np.testing.assert_array_equal(s0.info["privileged_obs"], s0.obs)  # at rest nothing is sensed
    s = noisy.step(s0, jnp.full(4, 0.5))
    v, w = float(s.info["speed"]), float(s.info["yaw_rate"])
    dt = RobotParams().control_dt  # from rest: the acceleration is the first step's motion / dt
    np.testing.assert_allclose(s.info["privileged_obs"], [1.5, 0.3, 1.5 - v, 0.3 - w, v / dt,
                                                          w / dt], rtol=1e-5, atol=1e-6)
    assert abs(float(s.obs[2]) - (1.5 - v)) > 1e-3 and abs(float(s.obs[3]) - (0.3 - w)) > 1e-3


@pytest.fixture(scope="module")
def extras_env():
    """The default robot observing its previous torques and its error integrals (12 inputs)."""
    from kamma_jax.envs import SkidSteerEnv

    return SkidSteerEnv(RobotParams(), TaskParams(obs_torques=True, obs_error_integral=True))


@pytest.fixture(scope="module")
def extras_step(extras_env):
    return jax.jit(extras_env.step)


@pytest.fixture(scope="module")
def extras_reset(extras_env):
    """Jitted too: a step of an eagerly reset state compiles apart from a step of a stepped one."""
    return jax.jit(extras_env.reset_to)


def test_torque_inputs_are_the_previous_commanded_torques(extras_env, extras_reset, extras_step):
    from kamma_jax.envs import SkidSteerEnv, observation_fields

    plain = SkidSteerEnv(RobotParams(), TaskParams())
    assert extras_env.observation_size == 12 and observation_fields(extras_env.task)[6:] == (
        "torque_fl", "torque_rl", "torque_fr", "torque_rr", "int_e_v", "int_e_omega")
    key, cmd = jax.random.PRNGKey(3), jnp.array([1.5, 0.0])
    s0, p0 = extras_reset(key, cmd), plain.reset_to(key, cmd)
    np.testing.assert_array_equal(s0.obs, np.concatenate([p0.obs, np.zeros(6)]))
    # Torque = 1.5 + 1.5 a on [0, 3] N·m: a = (1, -1, 0, 0.5) commands (3, 0, 1.5, 2.25). The
    # speed error after one step from rest, 1.5 - v > 1.3 m/s, is outside the 0.2 band: the
    # speed integral stays 0 (the yaw error, tiny, enters it).
    action = jnp.array([1.0, -1.0, 0.0, 0.5])
    s1, p1 = extras_step(s0, action), plain.step(p0, action)
    np.testing.assert_allclose(s1.obs[:10], np.concatenate([p1.obs, [3.0, 0.0, 1.5, 2.25]]), atol=1e-6)
    np.testing.assert_array_equal(s1.info["privileged_obs"][6:10], [3.0, 0.0, 1.5, 2.25])
    assert float(s1.obs[10]) == 0.0
    np.testing.assert_allclose(s1.obs[11], 0.1 * float(p1.obs[3]), rtol=1e-5, atol=1e-9)
    with pytest.raises(ValueError, match="task.obs_torques"):
        TaskParams(obs_torques="yes")


def test_error_integrals_sum_the_errors_inside_the_band(extras_env, extras_reset, extras_step):
    from kamma_jax.envs.skid_steer import integrate_errors

    # At rest with zero torque (action -1) under a 0.1 m/s, 0.05 rad/s command, both errors stay
    # inside the 0.2 band: after n steps of 0.1 s the integrals are 0.01 n m and 0.005 n rad.
    s = extras_reset(jax.random.PRNGKey(3), jnp.array([0.1, 0.05]))
    for n in range(1, 4):
        s = extras_step(s, -jnp.ones(4))
        np.testing.assert_allclose(s.obs[10:], [0.01 * n, 0.005 * n], atol=1e-6)
        np.testing.assert_array_equal(s.info["privileged_obs"][10:], s.obs[10:])
    # Hand-made steps (dt 0.1, band 0.2, limit 0.5): 0.45 + 0.1 * 0.1 = 0.46; e = -0.3 is
    # outside the band; 0.49 + 0.015 clips to 0.5.
    task = extras_env.task
    obs = lambda e_v, e_w: jnp.array([0.0, 0.0, e_v, e_w, 0.0, 0.0])  # noqa: E731
    np.testing.assert_allclose(integrate_errors(jnp.array([0.45, 0.0]), obs(0.1, -0.3), task, 0.1),
                               [0.46, 0.0], atol=1e-7)
    np.testing.assert_allclose(integrate_errors(jnp.array([0.49, -0.49]), obs(0.15, -0.15), task, 0.1),
                               [0.5, -0.5], atol=1e-7)
    with pytest.raises(ValueError, match="task.obs_error_integral"):
        TaskParams(obs_error_integral=1)
    with pytest.raises(ValueError, match="task.error_integral_limit"):
        TaskParams(error_integral_limit=-0.1)


@pytest.mark.parametrize("field, value, message", [
    ("mass", 0.0, "robot.mass"), ("mass", -1.0, "robot.mass"),
    ("wheel_radius", 0.0, "robot.wheel_radius"), ("yaw_inertia", -1.0, "robot.yaw_inertia"),
    ("wheel_inertia", 0.0, "robot.wheel_inertia"), ("friction", 0.0, "robot.friction"),
    ("torque_min", 4.0, "robot.torque_min"), ("physics_hz", 601, "robot.physics_hz"),
    ("control_hz", 0, "robot.control_hz"), ("episode_steps", 0, "robot.episode_steps"),
    ("wheel_damping", -0.1, "robot.wheel_damping"), ("wheel_geom", "box", "robot.wheel_geom"),
    ("wheel_mass", 7.0, "robot.wheel_mass"), ("yaw_inertia", 0.1, "robot.yaw_inertia"),
    ("track_width", 0.0, "robot.track_width"), ("flip_cos", 1.0, "robot.flip_cos"),
    ("friction_cone", "round", "robot.friction_cone"),
])
def test_invalid_robot_parameters_name_the_field(field, value, message):
    with pytest.raises(ValueError, match=message.replace(".", r"\.")):
        RobotParams(**{field: value})


@pytest.mark.parametrize("field, value", [("action_dim", 3), ("w_track", -1.0),
                                          ("v_cmd_low", 3.0), ("obs_noise_v", -0.1)])
def test_invalid_task_parameters_name_the_field(field, value):
    with pytest.raises(ValueError, match=f"task.{field}"):
        TaskParams(**{field: value})
