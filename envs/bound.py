"""The full-torque bound (SPEC §7): the lowest mean tracking error any admissible policy reaches."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from envs.skid_steer import SkidSteerEnv


def full_torque_speeds(env: SkidSteerEnv) -> jax.Array:
    """Forward speed after each control step of one episode at T_max on every wheel, from rest."""
    state = env.reset_to(jax.random.PRNGKey(0), jnp.zeros(2))
    full = jnp.ones(env.action_size)

    def step(state, _):
        state = env.step(state, full)
        return state, state.info["speed"]

    _, speeds = jax.lax.scan(step, state, None, length=env.robot.episode_steps)
    return speeds


def full_torque_bound(env: SkidSteerEnv, v_cmd: jax.Array) -> jax.Array:
    """mean_t max(0, v_cmd - v_max(t)) per commanded speed: no policy's mean error is lower."""
    v_max = full_torque_speeds(env)
    return jnp.mean(jnp.maximum(0.0, jnp.asarray(v_cmd)[..., None] - v_max), axis=-1)
