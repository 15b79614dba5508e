"""The settling error, gain and feed-forward error of a policy, against closed forms."""

from __future__ import annotations

import numpy as np
import pytest

from envs.expert import expert_torques
from envs.params import RobotParams, TaskParams
from kamma_jax.equilibrium import equilibrium, main

HOLD = 0.04 / 0.1175
"""Holding torque per m/s of the default robot: wheel damping / wheel radius, N·m per m/s."""


def test_a_linear_policy_settles_where_its_torque_meets_the_damping():
    # T = 8.75 e + 0.2 at v_cmd 1.5: 8.75 e + 0.2 = 0.340426 (1.5 - e) -> e = 0.310638 / 9.090426.
    linear = lambda obs: np.repeat(8.75 * obs[:, 2:3] + 0.2, 4, axis=1)  # noqa: E731
    r = equilibrium(linear, 1.5, HOLD)
    assert r["error"] == pytest.approx(0.034172, abs=2e-5)
    assert r["gain"] == pytest.approx(8.75, rel=1e-4)
    assert r["feed_forward"] == pytest.approx(0.2 - 0.510638, abs=1e-5)


def test_the_controller_settles_with_its_proportional_error():
    # K_p m / dt = 0.035 * 25 / 0.1 = 8.75 N·m per m/s on every wheel at zero yaw error, no
    # feed-forward: e* = HOLD v / (8.75 + HOLD) = 0.680851 / 9.090426 = 0.074898 at 2 m/s.
    robot, task = RobotParams(), TaskParams()
    r = equilibrium(lambda obs: np.asarray(expert_torques(obs, robot, task)), 2.0, HOLD)
    assert r["error"] == pytest.approx(0.074898, abs=2e-5)
    assert r["gain"] == pytest.approx(8.75, rel=1e-3)
    assert r["feed_forward"] == pytest.approx(-0.680851, abs=1e-5)


def test_the_stable_crossing_is_chosen_over_a_nearer_unstable_one():
    # T = hold (v_cmd - e) + 20 (e - 0.05)(e + 0.02) at v_cmd 1.5: the excess torque crosses 0
    # at e = -0.02 falling (slope -1.4: a faster chassis brakes less, it runs away) and at
    # e = +0.05 rising (slope +1.4, stable). The settling error is +0.05, the gain there
    # dT/de = -HOLD + 20 (2 e - 0.03) = 1.4 - HOLD (measured over +/-0.01 m/s around e*; the
    # quadratic's central difference is exact).
    def torque(obs):
        e = obs[:, 2:3]
        return np.repeat(HOLD * (1.5 - e) + 20 * (e - 0.05) * (e + 0.02), 4, axis=1)
    r = equilibrium(torque, 1.5, HOLD)
    assert r["error"] == pytest.approx(0.05, abs=1e-5)
    assert r["gain"] == pytest.approx(1.4 - HOLD, abs=3e-3)


def test_an_incremental_policy_settles_on_the_command_under_any_damping():
    # T = T_prev + 5 e - 0.1: with the previous torques at the holding torque HOLD (v_cmd - e)
    # of each speed, T - T_prev = 0 at e = 0.02 whatever the damping; dT/de along those
    # observations is 5 - hold. Without the torque inputs it would read T_prev = 0.
    incremental = lambda obs: obs[:, 6:10] + 5 * obs[:, 2:3] - 0.1  # noqa: E731
    for hold in (0.5 * HOLD, HOLD, 2 * HOLD):
        r = equilibrium(incremental, 1.5, hold, torque_inputs=True)
        assert r["error"] == pytest.approx(0.02, abs=2e-5)
        assert r["gain"] == pytest.approx(5.0 - hold, rel=1e-4)


def test_a_pi_policy_settles_on_the_command_at_the_integral_that_holds_the_speed():
    # T = 0.2 + 8.75 e + 2 I at v_cmd 1.5: at e = 0 the holding torque 0.510638 needs
    # I* = (0.510638 - 0.2) / 2 = 0.155319 m; halved damping (0.255319) needs I* = 0.027660.
    pi_law = lambda obs: np.repeat(0.2 + 8.75 * obs[:, 2:3] + 2.0 * obs[:, 6:7], 4, axis=1)  # noqa: E731
    for hold, i_star in ((HOLD, 0.155319), (0.5 * HOLD, 0.027660)):
        r = equilibrium(pi_law, 1.5, hold, integral_limit=0.5)
        assert r["error"] == 0.0 and r["integral"] == pytest.approx(i_star, abs=1e-5)
        assert r["gain"] == pytest.approx(8.75, rel=1e-4)
        assert r["feed_forward"] == pytest.approx(0.0, abs=1e-5)
    # With I clipped at 0.1 m the most it adds is 0.2 N·m: short of 0.310638, the integral
    # winds up to +0.1 and e* = (0.510638 - 0.2 - 0.2) / (8.75 + HOLD) = 0.012171.
    r = equilibrium(pi_law, 1.5, HOLD, integral_limit=0.1)
    assert r["integral"] == 0.1 and r["error"] == pytest.approx(0.012171, abs=2e-5)


def test_a_policy_that_never_meets_the_damping_has_no_equilibrium():
    r = equilibrium(lambda obs: np.zeros((len(obs), 4)), 1.0, -HOLD)
    assert np.isnan(r["error"]) and np.isnan(r["gain"])
    # With integrals the excess torque at e = 0 is the zero torque less the (negative) holding
    # torque, +HOLD·1 m/s at every integral: the speed runs off upwards, the integral winds down
    # to its clip and there is still no e*.
    r = equilibrium(lambda obs: np.zeros((len(obs), 4)), 1.0, -HOLD, integral_limit=0.5)
    assert np.isnan(r["error"]) and r["integral"] == -0.5
    assert r["feed_forward"] == pytest.approx(HOLD, rel=1e-6)


def test_a_pi_policy_with_no_crossing_at_zero_integral_winds_down_to_its_fixed_point():
    # T = 3 + 2 e + 4 I at v_cmd 1.5: at I = 0 the excess torque 2.489362 + 2.340426 e is positive
    # over all of +/-0.5 m/s (no e*), so the speed runs above the command and I falls. e* exists
    # from I = -0.330 down and is 0 at I* = -(3 - 0.510638) / 4 = -0.622340, gain 2.
    law = lambda obs: np.repeat(3.0 + 2.0 * obs[:, 2:3] + 4.0 * obs[:, 6:7], 4, axis=1)  # noqa: E731
    r = equilibrium(law, 1.5, HOLD, integral_limit=1.0)
    assert r["error"] == 0.0 and r["integral"] == pytest.approx(-0.622340, abs=1e-5)
    assert r["gain"] == pytest.approx(2.0, rel=1e-4)
    # Clipped at 0.5 it winds to -0.5, where e* = -(2.489362 - 2) / 2.340426 = -0.209091.
    r = equilibrium(law, 1.5, HOLD, integral_limit=0.5)
    assert r["integral"] == -0.5 and r["error"] == pytest.approx(-0.209091, abs=2e-5)


def test_the_command_rejects_too_few_commands(capsys):
    with pytest.raises(SystemExit):
        main(["some-run", "--commands", "1"])
    assert "--commands must be at least 2" in capsys.readouterr().err
