"""Expert schedules: the probability / blend weight of the expert as a pure function of step t."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from kamma_jax.config import SCHEDULES, ScheduleConfig


@struct.dataclass
class Schedule:
    """Traced schedule parameters, so agents with different schedules share one program."""

    kind: jax.Array
    decay_steps: jax.Array
    stages: jax.Array

    @classmethod
    def from_config(cls, cfg: ScheduleConfig) -> Schedule:
        return cls(jnp.asarray(SCHEDULES.index(cfg.kind), jnp.int32),
                   jnp.asarray(cfg.decay_steps, jnp.float32),
                   jnp.asarray(cfg.stages, jnp.float32))


def expert_weight(schedule: Schedule, step: jax.Array) -> jax.Array:
    """p_t in [0, 1]: linear max(0, 1 - t/T), exponential exp(-t/T), or staged 1 - floor(n t/T)/n."""
    frac = jnp.asarray(step, jnp.float32) / schedule.decay_steps
    linear = jnp.maximum(0.0, 1.0 - frac)
    exponential = jnp.exp(-frac)
    staged = jnp.maximum(0.0, 1.0 - jnp.floor(frac * schedule.stages) / schedule.stages)
    return jnp.select([schedule.kind == 0, schedule.kind == 1], [linear, exponential], staged)
