"""The reward-optimal policy by value iteration (envs/optimum.py) against cases solved by hand."""

from __future__ import annotations

import numpy as np
import pytest

from kamma_jax.envs import RobotParams, TaskParams, optimum

P = RobotParams()
GRID = optimum.default_grid(P, dv=0.005, dtorque=0.05)
COMMANDS = np.array([1.0, 1.5, 2.0])


def closed_form_speed(torque: float, t: np.ndarray) -> np.ndarray:
    """v(t) from rest under a constant torque on every wheel (the continuous-time model)."""
    m_eff = P.mass + 4 * P.wheel_inertia / P.wheel_radius**2
    k = 4 * P.wheel_damping / P.wheel_radius**2
    return 4 * torque / (P.wheel_radius * k) * (1 - np.exp(-k * t / m_eff))


def discounted(rewards: np.ndarray, gamma: float) -> np.ndarray:
    return (rewards * gamma ** np.arange(rewards.shape[-1])).sum(axis=-1)


def test_model_steps_the_closed_form_exactly():
    a, b = optimum.longitudinal_model(P)
    v = np.zeros(())
    for _ in range(30):
        v = a * v + b * 2.0
    np.testing.assert_allclose(v, closed_form_speed(2.0, np.array(3.0)), rtol=1e-9)


def test_tracking_only_optimum_is_the_full_torque_bound():
    free = TaskParams(w_acc=0.0, w_torque=0.0, bonus=0.0)
    speeds, _ = optimum.ramp_episodes(
        optimum.optimal_policies(COMMANDS, 0.9, P, free, GRID), COMMANDS, P, GRID)
    v_max = closed_form_speed(P.torque_max, 0.1 * np.arange(1, P.episode_steps + 1))
    bound = np.maximum(0.0, COMMANDS[:, None] - v_max).mean(axis=1)
    # the bound's rise is exact; the hold at the command costs at most the grid's resolution
    np.testing.assert_allclose(np.abs(COMMANDS[:, None] - speeds).mean(axis=1), bound, atol=3e-3)


def test_prohibitive_torque_cost_gives_zero_torque_and_error_equal_to_the_command():
    costly = TaskParams(w_torque=1e3)
    speeds, torques = optimum.ramp_episodes(
        optimum.optimal_policies(COMMANDS, 0.9, P, costly, GRID), COMMANDS, P, GRID)
    assert np.all(torques == P.torque_min)
    s = optimum.summary(speeds, torques, COMMANDS, P, costly)
    assert s["tracking_error"] == pytest.approx(COMMANDS.mean())


def test_spec_reward_optimum_beats_the_controller_on_its_own_objective():
    gamma, task = 0.9, TaskParams()
    speeds, torques = optimum.ramp_episodes(
        optimum.optimal_policies(COMMANDS, gamma, P, task, GRID), COMMANDS, P, GRID)
    c_speeds, c_torques = optimum.controller_episodes(COMMANDS, P, task)
    prev = np.concatenate([np.zeros((3, 1)), speeds[:, :-1]], axis=1)
    c_prev = np.concatenate([np.zeros((3, 1)), c_speeds[:, :-1]], axis=1)
    best = discounted(optimum.step_reward(prev, speeds, torques, COMMANDS[:, None], P, task), gamma)
    ctrl = discounted(optimum.step_reward(c_prev, c_speeds, c_torques, COMMANDS[:, None], P, task),
                      gamma)
    assert np.all(best >= ctrl - 1e-3)
    # the torque it is charged for makes it leave full torque while the error is still large
    first_eased = np.argmax(torques < P.torque_max, axis=1)
    assert np.all(COMMANDS - speeds[np.arange(3), first_eased] > 0.05)
