"""Per-env physics drawn from `Randomization` at reset, and the MJX model they make (SPEC §9)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from mujoco import mjx

from .params import Randomization

RANGES = ("mass_scale", "friction_scale", "damping_scale", "inertia_scale", "torque_gain",
          "noise_v", "noise_omega")
"""The uniformly drawn fields of a draw; `latency` (1.0 or 0.0) completes it."""


def sample(key: jax.Array, r: Randomization) -> dict[str, jax.Array]:
    """One env's draw: every range of `r` uniformly, and the latency flag with `r.latency_prob`.

    A pure function of `key`; a range with low == high draws exactly that value."""
    *keys, latency_key = jax.random.split(key, len(RANGES) + 1)
    draw = {name: jax.random.uniform(k, (), minval=getattr(r, name)[0], maxval=getattr(r, name)[1])
            for name, k in zip(RANGES, keys, strict=True)}
    draw["latency"] = (jax.random.uniform(latency_key, ()) < r.latency_prob).astype(jnp.float32)
    return draw


def randomized_model(sys: mjx.Model, draw: dict[str, jax.Array], chassis: int) -> mjx.Model:
    """The nominal `sys` with the draw's chassis mass and inertia, floor and wheel friction, and
    wheel damping and armature (the free joint's damping and armature are zero, so scaling every
    dof scales the wheels). Vmap it with the draws to get one model per env.

    Derived constants (body_invweight0, the contact regularisation scale) stay nominal: see
    envs/PHYSICS.md for why that does not matter here."""
    mass = draw["mass_scale"]
    return sys.tree_replace({
        "body_mass": sys.body_mass.at[chassis].multiply(mass),
        "body_inertia": sys.body_inertia.at[chassis].multiply(mass),
        "geom_friction": sys.geom_friction.at[:, 0].multiply(draw["friction_scale"]),
        "dof_damping": sys.dof_damping * draw["damping_scale"],
        "dof_armature": sys.dof_armature * draw["inertia_scale"],
    })
