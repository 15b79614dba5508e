"""Native C MuJoCo against MJX: the same episode from rest, with MJX's and with MuJoCo's settings."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from kamma_jax.envs import native
from kamma_jax.envs.bound import EPISODE_SEED

COMMANDS = np.array([1.0, 2.0])


@pytest.fixture(scope="module")
def mjx_controller(env, env_reset_to, env_step):
    """MJX speeds, torques and yaw rates of the Controller from rest: the loop of
    `envs.bound.episode_from_rest`, run through the session's compiled step."""
    expert = jax.jit(env.expert_action)
    out = []
    for c in COMMANDS:
        state = env_reset_to(jax.random.PRNGKey(EPISODE_SEED), jnp.array([c, 0.0]))
        rows = []
        for _ in range(env.robot.episode_steps):
            state = env_step(state, expert(state.obs))
            rows.append((float(state.info["speed"]), np.asarray(state.info["torques"]),
                         float(state.info["yaw_rate"])))
        out.append([np.array(x) for x in zip(*rows, strict=True)])
    return [np.stack(x) for x in zip(*out, strict=True)]


def controller(env):
    expert = jax.jit(env.expert_action)
    return lambda obs: np.asarray(expert(obs))


def test_native_with_mjx_settings_matches_mjx(env, mjx_controller):
    """Same MJCF, start state, observation and control step; the rest differs only in arithmetic:
    float64 C against float32 XLA, MuJoCo's Newton solver and line search against MJX's
    fixed-iteration one, and summation orders. So close (measured 8e-6 m/s), not bit for bit."""
    speeds, torques, yaw = mjx_controller
    policy = controller(env)
    for i, c in enumerate(COMMANDS):
        v, tau, w = native.episode_from_rest(env, policy, float(c), env.robot.episode_steps)
        np.testing.assert_allclose(v, speeds[i], atol=1e-4)
        # The expert's gain K_p m / dt = 8.75 N m per m/s turns 1e-4 m/s into ~1e-3 N m.
        np.testing.assert_allclose(tau, torques[i], atol=2e-3)
        assert np.max(np.abs(w)) < 1e-3 and np.max(np.abs(yaw[i])) < 1e-3
        # Sanity: the Controller ends near its command (steady-state error 0.04-0.08 m/s).
        assert 0.0 < c - v[-1] < 0.1


def test_mujoco_default_settings_stay_close(env, mjx_controller):
    """100 Newton / 50 line-search iterations and the noslip pass (MuJoCo's own solver options):
    with one rolling contact per wheel Newton has converged at 4 iterations, and noslip only
    removes the soft-contact creep, about 3e-4 m/s here."""
    speeds = mjx_controller[0]
    defaults = native.SolverSettings("defaults + noslip", iterations=100, ls_iterations=50,
                                     noslip_iterations=10)
    rows = native.compare(env, env.expert_action, COMMANDS, speeds, (native.SolverSettings(), defaults))
    for row in rows:
        assert row["max_speed_diff"] < 2e-3, row
        assert abs(row["native_error"] - row["mjx_error"]) < 1e-3, row
    np.testing.assert_allclose(rows[0]["mjx_error"], np.abs(COMMANDS[:, None] - speeds).mean())


def test_settings_map_onto_the_robot(env):
    robot = native.SolverSettings("x", iterations=100, cone="pyramidal", timestep_scale=0.5,
                                  wheel_geom="cylinder").robot(env.robot)
    assert (robot.solver_iterations, robot.ls_iterations, robot.friction_cone, robot.physics_hz,
            robot.substeps, robot.wheel_geom) == (100, 8, "pyramidal", 1200, 120, "cylinder")
    with pytest.raises(ValueError, match="timestep_scale"):
        native.SolverSettings("x", timestep_scale=7.0).robot(env.robot)
    with pytest.raises(ValueError, match="physics_hz"):  # 600 / 8 = 75 Hz: no multiple of 10 Hz
        native.SolverSettings("x", timestep_scale=8.0).robot(env.robot)
    with pytest.raises(ValueError, match="robot.friction_cone"):
        native.SolverSettings("x", cone="round").robot(env.robot)


def test_native_refuses_a_randomised_env(dr_env):
    with pytest.raises(ValueError, match="randomisation"):
        native.episode_from_rest(dr_env, lambda o: np.zeros(4), 1.5, 1)


def test_native_observation_carries_the_previous_torques():
    """With task.obs_torques a policy that adds 0.3 N·m to the torques it reads commands 0.3,
    0.6, 0.9, ... N·m: the native loop feeds each step's torques back as MJX's env does."""
    from kamma_jax.envs import RobotParams, SkidSteerEnv, TaskParams, torques_to_action

    env = SkidSteerEnv(RobotParams(), TaskParams(obs_torques=True))
    to_action = jax.jit(lambda t: torques_to_action(t, env.robot, 4))
    _, tau, _ = native.episode_from_rest(env, lambda o: np.asarray(to_action(o[6:10] + 0.3)), 1.5, 5)
    np.testing.assert_allclose(tau, np.repeat(0.3 * np.arange(1, 6)[:, None], 4, 1), atol=1e-5)


def test_native_observation_carries_the_error_integral():
    """With task.obs_error_integral and zero torque at a 0.1 m/s command the chassis stays at
    rest, e_v = 0.1 is inside the band and the speed integral reads 0.01 m more each step."""
    from kamma_jax.envs import RobotParams, SkidSteerEnv, TaskParams

    env = SkidSteerEnv(RobotParams(), TaskParams(obs_error_integral=True))
    seen = []
    native.episode_from_rest(env, lambda o: seen.append(o[6]) or -np.ones(4), 0.1, 4)
    np.testing.assert_allclose(seen, [0.0, 0.01, 0.02, 0.03], atol=1e-6)
