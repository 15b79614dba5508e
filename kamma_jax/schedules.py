"""Expert schedules: the probability / blend weight p of the expert, on a clock (a pure function
of step t, the thesis), performance-triggered (a pure update of p from the probe comparison), or
the earliest of the two (the lower p)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from kamma_jax.config import SCHEDULES, TRIGGERS, ScheduleConfig


@struct.dataclass
class Schedule:
    """Traced schedule parameters, so agents with different schedules share one program."""

    kind: jax.Array
    decay_steps: jax.Array
    stages: jax.Array
    trigger: jax.Array
    p_min: jax.Array
    p_max: jax.Array
    p_step: jax.Array
    handover_ratio: jax.Array
    takeback_ratio: jax.Array

    @classmethod
    def from_config(cls, cfg: ScheduleConfig) -> Schedule:
        f = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
        return cls(jnp.asarray(SCHEDULES.index(cfg.kind), jnp.int32), f(cfg.decay_steps),
                   f(cfg.stages), jnp.asarray(TRIGGERS.index(cfg.trigger), jnp.int32), f(cfg.p_min),
                   f(cfg.p_max), f(cfg.p_step), f(cfg.handover_ratio), f(cfg.takeback_ratio))


def expert_weight(schedule: Schedule, step: jax.Array) -> jax.Array:
    """Clock p_t in [0, 1]: linear max(0, 1 - t/T), exponential exp(-t/T), or staged 1 - floor(n t/T)/n."""
    frac = jnp.asarray(step, jnp.float32) / schedule.decay_steps
    linear = jnp.maximum(0.0, 1.0 - frac)
    exponential = jnp.exp(-frac)
    staged = jnp.maximum(0.0, 1.0 - jnp.floor(frac * schedule.stages) / schedule.stages)
    return jnp.select([schedule.kind == 0, schedule.kind == 1], [linear, exponential], staged)


def current(schedule: Schedule, step: jax.Array, p_adaptive: jax.Array) -> jax.Array:
    """The p acted on: the clock's p_t, the performance-triggered state, or the lower of them."""
    clock = expert_weight(schedule, step)
    return jnp.select([schedule.trigger == 0, schedule.trigger == 1], [clock, p_adaptive],
                      jnp.minimum(clock, p_adaptive))


def decision_base(schedule: Schedule, step: jax.Array, p_triggered: jax.Array) -> jax.Array:
    """The p a trigger decision moves: the triggered p, or under 'earliest' the p acted on, so a
    learner that passes late steps p below the clock's, not down a track still near p_max."""
    return jnp.where(schedule.trigger == 2, current(schedule, step, p_triggered), p_triggered)


def floor(schedule: Schedule) -> jax.Array:
    """The p at which the expert counts as handed over: 0 on the clock, else p_min."""
    return jnp.where(schedule.trigger == 0, 0.0, schedule.p_min)


def triggered_step(schedule: Schedule, p: jax.Array, decide: jax.Array, learner_error: jax.Array,
                   controller_error: jax.Array) -> jax.Array:
    """One decision of the performance trigger, where `decide`: p - p_step if the learner's error
    is at most handover_ratio x the Controller's, p + p_step if above takeback_ratio x it, else
    p; kept in [p_min, p_max]."""
    ahead = decide & (learner_error <= schedule.handover_ratio * controller_error)
    behind = decide & (learner_error > schedule.takeback_ratio * controller_error)
    moved = p + schedule.p_step * (behind.astype(jnp.float32) - ahead.astype(jnp.float32))
    return jnp.clip(moved, schedule.p_min, schedule.p_max)
