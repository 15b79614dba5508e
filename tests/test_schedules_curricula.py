"""Expert schedules and curricula as pure functions of the step, against hand values."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from kamma_jax.config import CurriculumConfig, ScheduleConfig
from kamma_jax.curricula import Curriculum, bd_means, gv_sigma, sample_speeds
from kamma_jax.schedules import Schedule, expert_weight


@pytest.mark.parametrize("kind, step, value", [
    ("linear", 0, 1.0), ("linear", 25, 0.75), ("linear", 100, 0.0), ("linear", 150, 0.0),
    ("exponential", 0, 1.0), ("exponential", 100, math.exp(-1)), ("exponential", 200, math.exp(-2)),
    ("staged", 10, 1.0), ("staged", 30, 0.75), ("staged", 99, 0.25), ("staged", 100, 0.0),
])
def test_schedule_values(kind, step, value):
    s = Schedule.from_config(ScheduleConfig(kind=kind, decay_steps=100, stages=4))
    np.testing.assert_allclose(float(expert_weight(s, jnp.asarray(step))), value, rtol=1e-6)


def curriculum(kind, **kw):
    return Curriculum.from_config(CurriculumConfig(kind=kind, horizon_steps=1000, **kw))


def test_gv_sigma_grows_monotonically_from_narrow_to_wide():
    cur = curriculum("gv")
    sig = [float(gv_sigma(cur, jnp.asarray(t))) for t in (0, 250, 500, 1000, 5000)]
    np.testing.assert_allclose(sig, [0.05, 0.1625, 0.275, 0.5, 0.5], rtol=1e-6)
    staged = curriculum("gv", gv_stages=4)
    np.testing.assert_allclose(float(gv_sigma(staged, jnp.asarray(300))), 0.1625, rtol=1e-6)


def test_gv_sample_spread_grows():
    cur = curriculum("gv")
    n = 20000
    early = np.asarray(sample_speeds(cur, jax.random.PRNGKey(0), jnp.asarray(0), n))
    late = np.asarray(sample_speeds(cur, jax.random.PRNGKey(1), jnp.asarray(1000), n))
    # N(1.5, 0.05^2) is never clipped at 10 sigma: std 0.05 within 3 %, mean within 5 sigma.
    assert abs(early.std() - 0.05) < 0.0015 and abs(early.mean() - 1.5) < 5 * 0.05 / np.sqrt(n)
    # N(1.5, 0.5^2) clipped to [1, 2]: 31.7 % of the mass sits on the bounds; std > 0.35.
    on_bounds = np.mean((late == 1.0) | (late == 2.0))
    assert abs(on_bounds - 0.3173) < 0.015 and late.std() > 0.35
    assert late.min() == 1.0 and late.max() == 2.0


def test_bd_modes_drift_apart():
    cur = curriculum("bd")
    np.testing.assert_allclose([float(x) for x in bd_means(cur, jnp.asarray(0))], [1.5, 1.5])
    np.testing.assert_allclose([float(x) for x in bd_means(cur, jnp.asarray(500))], [1.25, 1.75])
    np.testing.assert_allclose([float(x) for x in bd_means(cur, jnp.asarray(2000))], [1.0, 2.0])
    n = 20000
    mid = np.asarray(sample_speeds(cur, jax.random.PRNGKey(2), jnp.asarray(500), n))
    lo, hi = mid[mid < 1.5], mid[mid >= 1.5]
    # Two modes N(1.25, 0.05^2) and N(1.75, 0.05^2), equal weights.
    assert abs(len(lo) / n - 0.5) < 5 * 0.5 / np.sqrt(n)
    assert abs(lo.mean() - 1.25) < 0.003 and abs(hi.mean() - 1.75) < 0.003
    assert abs(lo.std() - 0.05) < 0.003


def test_uniform_curriculum_covers_the_range():
    cur = curriculum("none")
    s = np.asarray(sample_speeds(cur, jax.random.PRNGKey(3), jnp.asarray(0), 20000))
    assert s.min() >= 1.0 and s.max() <= 2.0
    assert abs(s.mean() - 1.5) < 0.01 and abs(s.std() - 1 / np.sqrt(12)) < 0.005
