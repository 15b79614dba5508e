"""Command curricula (none, GV, BD) as pure functions of the training step (SPEC §6)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from kamma_jax.config import CURRICULA, CurriculumConfig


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

    @classmethod
    def from_config(cls, cfg: CurriculumConfig) -> Curriculum:
        f = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
        return cls(jnp.asarray(CURRICULA.index(cfg.kind), jnp.int32), f(cfg.horizon_steps),
                   f(cfg.v_low), f(cfg.v_high), f(cfg.gv_sigma_start), f(cfg.gv_sigma_end),
                   f(cfg.gv_stages), f(cfg.bd_std))


def progress(cur: Curriculum, step: jax.Array) -> jax.Array:
    """Fraction of the horizon done, in [0, 1]; GV with n stages moves in steps of 1/n."""
    frac = jnp.clip(jnp.asarray(step, jnp.float32) / cur.horizon, 0.0, 1.0)
    staged = jnp.floor(frac * jnp.maximum(cur.stages, 1.0)) / jnp.maximum(cur.stages, 1.0)
    return jnp.where(cur.stages > 0, staged, frac)


def gv_sigma(cur: Curriculum, step: jax.Array) -> jax.Array:
    """GV std: from sigma_start to sigma_end over the horizon, monotonically."""
    return cur.sigma_start + (cur.sigma_end - cur.sigma_start) * progress(cur, step)


def bd_means(cur: Curriculum, step: jax.Array) -> tuple[jax.Array, jax.Array]:
    """BD mode means: both at the centre at step 0, at v_low and v_high at the horizon."""
    frac = jnp.clip(jnp.asarray(step, jnp.float32) / cur.horizon, 0.0, 1.0)
    centre = 0.5 * (cur.v_low + cur.v_high)
    half = 0.5 * (cur.v_high - cur.v_low) * frac
    return centre - half, centre + half


def state(cur: Curriculum, step: jax.Array) -> dict[str, jax.Array]:
    """What the curriculum is doing at `step`, for logs."""
    lo, hi = bd_means(cur, step)
    return {"curriculum_sigma": gv_sigma(cur, step), "curriculum_mu_lo": lo,
            "curriculum_mu_hi": hi}


def sample_speeds(cur: Curriculum, key: jax.Array, step: jax.Array, n: int) -> jax.Array:
    """n commanded speeds drawn from the curriculum at `step`."""
    k_u, k_n, k_mode = jax.random.split(key, 3)
    uniform = jax.random.uniform(k_u, (n,), minval=cur.v_low, maxval=cur.v_high)
    normal = jax.random.normal(k_n, (n,))
    centre = 0.5 * (cur.v_low + cur.v_high)
    gv = centre + gv_sigma(cur, step) * normal
    lo, hi = bd_means(cur, step)
    bd = jnp.where(jax.random.bernoulli(k_mode, 0.5, (n,)), hi, lo) + cur.bd_std * normal
    speeds = jnp.select([cur.kind == 0, cur.kind == 1], [uniform, gv], bd)
    return jnp.clip(speeds, cur.v_low, cur.v_high)
