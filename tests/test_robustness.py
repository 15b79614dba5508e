"""Evaluation under shifted physics: the shifts do what they say, and the suite writes its table."""

from __future__ import annotations

import json

import jax
import numpy as np
import pytest

from kamma_jax import config as C
from kamma_jax import evaluate, robustness
from kamma_jax.envs import full_torque_speeds
from kamma_jax.errors import UserError
from kamma_jax.packs import make_env
from tests.conftest import TINY

ONE_STEP = C.from_dict({**TINY, "robot": {"episode_steps": 1}})


def first_step_speed(settings: tuple[robustness.Setting, ...]) -> float:
    """Forward speed 0.1 s after full torque on every wheel from rest, on the shifted robot."""
    env = make_env(robustness.shifted(ONE_STEP, settings)[0])
    return float(jax.jit(lambda: full_torque_speeds(env))()[0])


def test_doubled_mass_slows_the_start_as_the_effective_mass_predicts():
    """Rolling without slip, 4 T / R = (m + 4 j / R^2) a: with T = 3 N m, R = 0.1175 m and the
    wheel armature j = 0.85 kg m^2 the wheels add 246.27 kg, so a = 102.128 / 271.27 = 0.3765
    m/s^2 at m = 25 kg and 102.128 / 296.27 = 0.3447 m/s^2 at 50 kg (ratio 0.9156, not 0.5).
    Wheel damping (0.04 N m s/rad at ~0.15 rad/s) takes off about 0.2 % and MuJoCo's soft
    contact about 0.8 % more, alike at both masses, so their ratio is closer than either."""
    nominal, doubled = first_step_speed(()), first_step_speed((("robot.mass", 50.0),))
    assert nominal == pytest.approx(0.1 * 0.37649, rel=0.015)
    assert doubled == pytest.approx(0.1 * 0.34472, rel=0.015)
    assert doubled / nominal == pytest.approx(0.91562, rel=0.003)


def test_suite_shifts_set_the_fields_they_name():
    shifts = {s.name: robustness.shifted(ONE_STEP, s.settings)
              for s in robustness.robustness_suite(ONE_STEP)}
    assert len(shifts) == 11
    nominal, ramp = shifts["nominal"]
    assert not nominal.randomization.enabled and ramp == (1.0, 2.0, 50)
    assert nominal.robot == ONE_STEP.robot and nominal.task == ONE_STEP.task
    assert shifts["mass-20pct"][0].robot.mass == pytest.approx(20.0)
    assert shifts["mass+20pct"][0].robot.mass == pytest.approx(30.0)
    assert shifts["damping-x2"][0].robot.wheel_damping == pytest.approx(0.08)
    gain = shifts["torque-gain-0.9"][0].randomization
    assert gain.enabled and gain.torque_gain == (0.9, 0.9) and gain.latency_prob == 0.0
    assert gain.mass_scale == (1.0, 1.0) and gain.noise_v == (0.0, 0.0)
    assert shifts["latency-1-step"][0].randomization.latency_prob == 1.0
    assert shifts["obs-noise"][0].task.obs_noise_omega == 0.05
    assert shifts["ramp-0.5-2.5"][1] == (0.5, 2.5, 50)


def test_bad_settings_say_what_is_allowed():
    with pytest.raises(UserError, match="not a setting"):
        robustness.shifted(ONE_STEP, (("robot.nope", 1),))
    with pytest.raises(UserError, match="friction must be a positive"):
        robustness.shifted(ONE_STEP, (("robot.friction", -1),))
    with pytest.raises(UserError, match="group.FIELD=VALUE"):
        robustness.parse_setting("robot.mass")
    settings = (robustness.parse_setting("robot.mass=30"), robustness.parse_setting("ramp=[0.5, 2.5]"))
    assert settings == (("robot.mass", 30), ("ramp", [0.5, 2.5]))
    assert robustness.shift_name(settings) == "robot.mass=30_ramp=0.5_2.5"


def test_suite_command_writes_the_table(tiny_mixed_run, monkeypatch, capsys):
    """Two of the suite's shifts (each compiles its own rollout): one step of action latency
    delays every torque, so the Controller tracks the ramp worse than on the nominal robot."""
    full = robustness.robustness_suite
    monkeypatch.setitem(robustness.SUITES, "robustness", lambda cfg: [
        s for s in full(cfg) if s.name in ("nominal", "latency-1-step")])
    assert evaluate.main([str(tiny_mixed_run), "--suite", "robustness"]) == 0
    rows = json.loads((tiny_mixed_run / "robustness.json").read_text())["rows"]
    assert [r["shift"] for r in rows] == ["nominal", "latency-1-step"]
    for r in rows:
        assert r["ratio"] == pytest.approx(r["policy_tracking_error"] / r["controller_tracking_error"])
        shift = json.loads((tiny_mixed_run / f"eval_shift_{r['shift']}.json").read_text())
        assert len(shift["commands"]) == 50 and len(shift["policy"]["tracking_error"]) == 2
    assert rows[1]["controller_tracking_error"] > rows[0]["controller_tracking_error"]
    table = (tiny_mixed_run / "robustness.md").read_text()
    assert "| latency-1-step | randomization.latency_prob=1.0 |" in table
    assert "latency-1-step" in capsys.readouterr().out


def test_summary_reads_every_agent_against_the_controller():
    """Three agents' per-command errors, by hand: means 0.3, 0.5, 0.35 m/s against a Controller
    mean of 0.4, so the mean is 0.3833, the median agent 0.35, the worst 0.5, two of three at
    or below the Controller."""
    policy = np.array([[0.2, 0.4], [0.5, 0.5], [0.3, 0.4]])
    s = robustness.summary(policy, np.array([0.35, 0.45]))
    assert s["policy_tracking_error"] == pytest.approx(1.15 / 3)
    # deviations -1/12, 7/60, -1/30: variance (25 + 49 + 4) / 3600 / 3 = 0.065 / 9
    assert s["policy_tracking_error_std"] == pytest.approx(np.sqrt(0.065 / 9))
    assert s["policy_tracking_error_median"] == pytest.approx(0.35)
    assert s["policy_tracking_error_worst"] == pytest.approx(0.5)
    assert s["controller_tracking_error"] == pytest.approx(0.4)
    assert s["ratio"] == pytest.approx(1.15 / 1.2)
    assert s["agents_at_or_below_controller"] == 2
    row = robustness.table([{"shift": "nominal", "settings": {}, "labels": ["a", "b", "c"],
                             "summary": s}]).splitlines()[-1]
    assert row == "| nominal | - | 0.3833 ± 0.0850 | 0.3500 | 0.5000 | 0.4000 | 0.958 | 2/3 |"
