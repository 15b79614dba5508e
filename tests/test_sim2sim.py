"""Sim-to-sim of a run's policies (kamma_jax.sim2sim) against a speed derived by hand."""

from __future__ import annotations

import json

import numpy as np
import pytest

from kamma_jax import sim2sim
from kamma_jax.envs import RobotParams
from kamma_jax.envs.native import SETTINGS


@pytest.fixture(scope="module")
def compared(tiny_mixed_run):
    assert sim2sim.main([str(tiny_mixed_run), "--commands", "1"]) == 0
    return json.loads((tiny_mixed_run / "sim2sim.json").read_text()), tiny_mixed_run


def test_controller_matches_the_analytic_full_torque_run_in_both_simulators(compared):
    payload, _ = compared
    # v_cmd = 1 m/s, 10 control steps from rest: the Controller's side torque K_p m e / dt =
    # 8.75 e N m stays above T_max = 3 while e > 0.34, i.e. all 10 steps, so the speed is the
    # damped full-torque run v(t) = (F / k)(1 - exp(-k t / m_eff)) (envs/PHYSICS.md).
    p = RobotParams()
    r2 = p.wheel_radius ** 2
    force, k = 4 * p.torque_max / p.wheel_radius, 4 * p.wheel_damping / r2
    m_eff = p.mass + 4 * p.wheel_inertia / r2
    t = 0.1 * np.arange(1, 11)
    expected = np.mean(1.0 - force / k * (1 - np.exp(-k * t / m_eff)))
    rows = {r["setting"]: r for r in payload["policies"]["controller"]["settings"]}
    assert rows["as MJX"]["mjx_error"] == pytest.approx(expected, rel=2e-3)
    assert rows["as MJX"]["native_error"] == pytest.approx(expected, rel=2e-3)
    assert rows["as MJX"]["max_speed_diff"] < 1e-4


def test_every_policy_and_setting_is_compared_and_written(compared):
    payload, run = compared
    assert list(payload["policies"]) == ["controller", "d4/seed0", "d1/seed0"]
    for res in payload["policies"].values():
        assert [r["setting"] for r in res["settings"]] == [s.name for s in SETTINGS]
        assert all(np.isfinite([r["native_error"], r["mjx_error"], r["max_speed_diff"]]).all()
                   for r in res["settings"])
        assert np.shape(res["traces"]["MJX"]) == (1, 10)
    md = (run / "sim2sim.md").read_text()
    assert md.count("| d4 | 1 |") == md.count("| d1 | 1 |") == len(SETTINGS)
    assert (run / "sim2sim.png").stat().st_size > 10_000
