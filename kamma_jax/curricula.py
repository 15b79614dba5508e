"""Command curricula (none, GV, BD) as pure functions of their progress in [0, 1] (SPEC §6):
on a clock, the fraction of the horizon done (the thesis); performance-triggered, a level that
grows by a step each time the learner passes a probe decision; or the further of the two."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from kamma_jax.config import CURRICULA, TRIGGERS, CurriculumConfig


@struct.dataclass
class Curriculum:
    """Traced curriculum parameters, so agents with different curricula share one program."""

    kind: jax.Array
    horizon: jax.Array
    v_low: jax.Array
    v_high: jax.Array
    sigma_start: jax.Array
    sigma_end: jax.Array
    stages: jax.Array
    bd_std: jax.Array
    trigger: jax.Array
    level_step: jax.Array
    advance_ratio: jax.Array

    @classmethod
    def from_config(cls, cfg: CurriculumConfig) -> Curriculum:
        f = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
        return cls(jnp.asarray(CURRICULA.index(cfg.kind), jnp.int32), f(cfg.horizon_steps),
                   f(cfg.v_low), f(cfg.v_high), f(cfg.gv_sigma_start), f(cfg.gv_sigma_end),
                   f(cfg.gv_stages), f(cfg.bd_std), jnp.asarray(TRIGGERS.index(cfg.trigger), jnp.int32),
                   f(cfg.level_step), f(cfg.advance_ratio))


def _clock(cur: Curriculum, step: jax.Array) -> jax.Array:
    return jnp.clip(jnp.asarray(step, jnp.float32) / cur.horizon, 0.0, 1.0)


def _chosen(cur: Curriculum, clock: jax.Array, level: jax.Array | float) -> jax.Array:
    """The progress the trigger picks: the clock's, the triggered level, or the further."""
    return jnp.select([cur.trigger == 0, cur.trigger == 1], [clock, jnp.asarray(level)],
                      jnp.maximum(clock, level))


def progress(cur: Curriculum, step: jax.Array, level: jax.Array | float = 0.0) -> jax.Array:
    """GV's progress in [0, 1]: the fraction of the horizon done (with n stages in steps of
    1/n), the triggered `level`, or the further of them (`curriculum.trigger`)."""
    frac = _clock(cur, step)
    staged = jnp.floor(frac * jnp.maximum(cur.stages, 1.0)) / jnp.maximum(cur.stages, 1.0)
    return _chosen(cur, jnp.where(cur.stages > 0, staged, frac), level)


def _bd_progress(cur: Curriculum, step: jax.Array, level: jax.Array | float) -> jax.Array:
    """BD's drift in [0, 1] (BD has no stages)."""
    return _chosen(cur, _clock(cur, step), level)


def gv_sigma(cur: Curriculum, step: jax.Array, level: jax.Array | float = 0.0) -> jax.Array:
    """GV std: from sigma_start to sigma_end as the curriculum progresses, monotonically."""
    return cur.sigma_start + (cur.sigma_end - cur.sigma_start) * progress(cur, step, level)


def bd_means(cur: Curriculum, step: jax.Array,
             level: jax.Array | float = 0.0) -> tuple[jax.Array, jax.Array]:
    """BD mode means: both at the centre at progress 0, at v_low and v_high at progress 1."""
    frac = _bd_progress(cur, step, level)
    centre = 0.5 * (cur.v_low + cur.v_high)
    half = 0.5 * (cur.v_high - cur.v_low) * frac
    return centre - half, centre + half


def acted_progress(cur: Curriculum, step: jax.Array,
                   level: jax.Array | float = 0.0) -> jax.Array:
    """The progress the curriculum acts on at `step` (and `level`): BD's drift, GV's widening,
    1 for uniform commands."""
    return jnp.where(cur.kind == 2, _bd_progress(cur, step, level),
                     jnp.where(cur.kind == 1, progress(cur, step, level), 1.0))


def state(cur: Curriculum, step: jax.Array, level: jax.Array | float = 0.0) -> dict[str, jax.Array]:
    """What the curriculum is doing at `step` (and `level`), for logs."""
    lo, hi = bd_means(cur, step, level)
    return {"curriculum_sigma": gv_sigma(cur, step, level), "curriculum_mu_lo": lo,
            "curriculum_mu_hi": hi, "curriculum_progress": acted_progress(cur, step, level)}


def decision_base(cur: Curriculum, step: jax.Array, level: jax.Array) -> jax.Array:
    """The level a trigger decision moves: the triggered level, or under 'earliest' the
    progress acted on (the further of clock and level), so a pass moves past the clock."""
    return jnp.where(cur.trigger == 2, acted_progress(cur, step, level), level)


def triggered_level(cur: Curriculum, level: jax.Array, decide: jax.Array,
                    learner_error: jax.Array, controller_error: jax.Array) -> jax.Array:
    """One decision of the performance trigger, where `decide`: the level grows by level_step
    (up to 1) if the learner's error on the current commands is at most advance_ratio x the
    Controller's; it never shrinks (curricula are monotone, SPEC §6)."""
    passed = decide & (learner_error <= cur.advance_ratio * controller_error)
    return jnp.minimum(1.0, level + cur.level_step * passed.astype(jnp.float32))


def sample_speeds(cur: Curriculum, key: jax.Array, step: jax.Array, n: int,
                  level: jax.Array | float = 0.0) -> jax.Array:
    """n commanded speeds drawn from the curriculum at `step` (and `level`)."""
    k_u, k_n, k_mode = jax.random.split(key, 3)
    uniform = jax.random.uniform(k_u, (n,), minval=cur.v_low, maxval=cur.v_high)
    normal = jax.random.normal(k_n, (n,))
    centre = 0.5 * (cur.v_low + cur.v_high)
    gv = centre + gv_sigma(cur, step, level) * normal
    lo, hi = bd_means(cur, step, level)
    bd = jnp.where(jax.random.bernoulli(k_mode, 0.5, (n,)), hi, lo) + cur.bd_std * normal
    speeds = jnp.select([cur.kind == 0, cur.kind == 1], [uniform, gv], bd)
    return jnp.clip(speeds, cur.v_low, cur.v_high)
