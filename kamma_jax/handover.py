"""Performance-triggered hand-over (issue 13): the probe pairs' bookkeeping, the comparison they
feed, and the adaptive state the triggers move.

A probe pair is two envs reset together with the same command and the same reset key (so the
same heading, noise and randomisation draws): one driven by the noise-free learner alone, its
twin by the Controller alone. When either ends its episode, the pair yields the learner's and the
Controller's mean |e_v| over the same steps of the same command. Once `window` such episodes have
accumulated, their means decide one step of the triggered schedule and curriculum
(`schedules.triggered_step`, `curricula.triggered_level`). Pairs start staggered over one
episode length, so decisions come evenly rather than in bursts. Everything here is a pure
function of the explicit state, which lives in `TrainState.adaptive` and so in checkpoints.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from kamma_jax import curricula, schedules

FLOOR_TOLERANCE = 1e-6
"""p counts as at its floor within this (p_max - k p_step is not exact in float32)."""


@struct.dataclass
class Probes:
    """K probe pairs: env states, steps into the current probe episode (negative: waiting for
    its staggered start) and the summed |e_v| of learner and Controller this episode."""

    learner: Any
    controller: Any
    t: jax.Array
    err_learner: jax.Array
    err_controller: jax.Array


@struct.dataclass
class Adaptive:
    """Per-agent state of the triggers and of the hand-over bookkeeping.

    p, level: the triggered expert probability and curriculum progress (used only where the
    agent's trigger is not 'clock'); sum_*, count: mean probe errors since the last decision;
    handover_episode / curriculum_full_episode: training episodes done when the p acted on first
    reached its floor / the curriculum first reached full progress, -1 until then (for every
    agent, clock or triggered, so the grid can compare them); probes: None without probe pairs.
    """

    p: jax.Array
    level: jax.Array
    sum_learner: jax.Array
    sum_controller: jax.Array
    count: jax.Array
    handover_episode: jax.Array
    curriculum_full_episode: jax.Array
    probes: Probes | None


def init(schedule: schedules.Schedule, probes: Probes | None) -> Adaptive:
    """Triggered p at p_max, curriculum at its start, nothing compared or handed over yet."""
    zero, never = jnp.zeros(()), jnp.full((), -1, jnp.int32)
    return Adaptive(schedule.p_max, zero, zero, zero, jnp.zeros((), jnp.int32), never, never,
                    probes)


def start_offsets(pairs: int, episode_steps: int) -> jax.Array:
    """Initial `t` of each pair: pair i waits i x episode_steps / pairs steps before it starts."""
    return -((jnp.arange(pairs) * episode_steps) // pairs).astype(jnp.int32)


def probe_episodes(probes: Probes, abs_e_learner: jax.Array, abs_e_controller: jax.Array,
                   done_learner: jax.Array, done_controller: jax.Array
                   ) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array, Probes]:
    """Fold one step of every pair into its episode.

    Returns (finished, learner mean error, Controller mean error, restart, probes): `finished`
    marks pairs whose episode ended this step (either env done), with both means over the same
    steps; `restart` marks pairs to reset now (finished, or their staggered start has come);
    the returned probes have t and the sums advanced and zeroed where `restart` (the caller
    swaps in the fresh env states).
    """
    t = probes.t + 1
    active = t > 0
    err_l = probes.err_learner + jnp.where(active, abs_e_learner, 0.0)
    err_c = probes.err_controller + jnp.where(active, abs_e_controller, 0.0)
    finished = active & ((done_learner > 0) | (done_controller > 0))
    steps = jnp.maximum(t, 1).astype(jnp.float32)
    restart = finished | (t == 0)
    zero = jnp.zeros_like(err_l)
    out = probes.replace(t=jnp.where(restart, 0, t), err_learner=jnp.where(restart, zero, err_l),
                         err_controller=jnp.where(restart, zero, err_c))
    return finished, err_l / steps, err_c / steps, restart, out


def decide(state: Adaptive, schedule: schedules.Schedule, cur: curricula.Curriculum,
           window: jax.Array, step: jax.Array, finished: jax.Array, mean_learner: jax.Array,
           mean_controller: jax.Array) -> tuple[Adaptive, jax.Array]:
    """Add the finished probe episodes; once `window` have accumulated, one decision of both
    triggers on their means (moving what acts at env step `step` under 'earliest'), and the
    accumulators restart. Also returns whether it decided."""
    count = state.count + finished.sum().astype(jnp.int32)
    s_l = state.sum_learner + jnp.sum(jnp.where(finished, mean_learner, 0.0))
    s_c = state.sum_controller + jnp.sum(jnp.where(finished, mean_controller, 0.0))
    now = count >= window
    n = jnp.maximum(count, 1).astype(jnp.float32)
    learner, controller = s_l / n, s_c / n
    p = schedules.triggered_step(schedule, schedules.decision_base(schedule, step, state.p), now,
                                 learner, controller)
    level = curricula.triggered_level(cur, curricula.decision_base(cur, step, state.level), now,
                                      learner, controller)
    zero = jnp.zeros(())
    return state.replace(p=p, level=level, sum_learner=jnp.where(now, zero, s_l),
                         sum_controller=jnp.where(now, zero, s_c),
                         count=jnp.where(now, 0, count)), now


def track(state: Adaptive, p: jax.Array, p_floor: jax.Array, progress: jax.Array,
          episodes: jax.Array) -> Adaptive:
    """Record the first training episode at which p reached its floor and the curriculum its
    full progress (`episodes`: training episodes done before this step)."""
    def first(seen: jax.Array, now: jax.Array) -> jax.Array:
        return jnp.where((seen < 0) & now, episodes.astype(jnp.int32), seen)
    at_floor = p <= p_floor + FLOOR_TOLERANCE
    return state.replace(handover_episode=first(state.handover_episode, at_floor),
                         curriculum_full_episode=first(state.curriculum_full_episode,
                                                       progress >= 1.0))
