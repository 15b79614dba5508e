"""Episodes from rest under a fixed policy, and the full-torque bound (SPEC §7): the lowest mean
tracking error any admissible policy reaches."""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp

from .skid_steer import SkidSteerEnv

STEADY_SECONDS = 3.0
"""The SPEC §7 ramp metric's steady-state window: the last 3 s of an episode."""

EPISODE_SEED = 0
"""Seed of the reset key of every episode from rest: it fixes the start heading (and, with
randomisation on, the drawn physics)."""


class Episode(NamedTuple):
    """Per control step of one episode: forward speed, commanded torques (steps, 4), yaw rate
    and the environment reward r_env (SPEC §3, no guidance)."""

    speed: jax.Array
    torques: jax.Array
    yaw_rate: jax.Array
    reward: jax.Array


def episode_from_rest(env: SkidSteerEnv, policy: Callable[[jax.Array], jax.Array],
                      command: jax.Array, steps: int) -> Episode:
    """One episode from rest with speed command `command` (yaw 0), after each control step;
    `policy` maps an observation to the env's brax action. The torques are the applied ones
    unless randomisation scales or delays them. Pure: vmap it over commands or policies."""
    state = env.reset_to(jax.random.PRNGKey(EPISODE_SEED),
                         jnp.stack([jnp.asarray(command, jnp.float32), jnp.float32(0.0)]))

    def step(state, _):
        state = env.step(state, policy(state.obs))
        return state, Episode(state.info["speed"], state.info["torques"], state.info["yaw_rate"],
                              state.reward)

    return jax.lax.scan(step, state, None, length=steps)[1]


def full_torque_speeds(env: SkidSteerEnv) -> jax.Array:
    """Forward speed after each control step of one episode at T_max on every wheel, from rest."""
    full = jnp.ones(env.action_size)
    return episode_from_rest(env, lambda _: full, 0.0, env.robot.episode_steps)[0]


def full_torque_bound(env: SkidSteerEnv, v_cmd: jax.Array) -> jax.Array:
    """mean_t max(0, v_cmd - v_max(t)) per commanded speed: no policy's mean error is lower."""
    v_max = full_torque_speeds(env)
    return jnp.mean(jnp.maximum(0.0, jnp.asarray(v_cmd)[..., None] - v_max), axis=-1)
