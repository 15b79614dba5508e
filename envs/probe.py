"""A pure-JAX speed-tracking probe with a closed-form optimal policy, for learning tests on CPU.

A leaky point mass driven by the mean of four wheel torques T_i in [T_min, T_max]:

    v' = v + dt (g mean(T) - c v) = a v + b mean(T),   a = 1 - c dt,  b = g dt,
    r  = -w (v_cmd - v')^2.

Why the one-step deadbeat torque T*(s) = (v_cmd - a v) / b is optimal for every discount:
every reward is <= 0, and T* earns r = 0 now and puts v' = v_cmd, from where T* earns 0 again.
So V*(s) = 0 wherever T* is admissible, Q*(s, T) = -w (v_cmd - a v - b T)^2, and T* is the
unique maximising mean torque, whatever gamma. T* is admissible in every reachable state: speeds
start in [0, v0_max] and no torques take them out of [0, V] with V = max(v0_max, b T_max / (1 - a))
(3.75 m/s with the defaults); over v in [0, V] and v_cmd in [v_low, v_high] = [1, 2] the defaults
(a = 0.2, b = 1 m/s per N m) give T* = v_cmd - 0.2 v in [0.25, 2] N m, inside [0, 3].

In the observation's terms (v = v_cmd - e_v): T* = ((1 - a) v_cmd + a e_v) / b, a feed-forward
on the command plus a small error gain. The expert is a P-controller with half the gain that
would be deadbeat without losses, T_exp = e_v / (2 b) clipped to the limits, and no
feed-forward: it settles at v = v_cmd / (3 - 2a) = v_cmd / 2.6 and is off the optimum by
((1 - a) v_cmd + (a - 1/2) e_v) / b >= 0.5 v_cmd where e_v >= 0 and by T* where it clips to 0:
at least 0.5 N m over v in [0, v0_max], 0.25 N m anywhere, so a guided learner must surpass it.

The env follows what `kamma_jax.trainer.Trainer` needs (its `TrackingEnv`): the robot's
observation layout [v_cmd, omega_cmd, e_v, e_omega, a_v, a_omega] (no yaw: omega stays 0), four
brax actions in [-1, 1] mapped to torques T_min + (a + 1)/2 (T_max - T_min), brax `State`s with
`info['truncation']`, `info['torques']` and `metrics['abs_e_v']`.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
from brax.envs.base import State


@dataclass(frozen=True)
class ProbeParams:
    """Dynamics, reward and episode of the probe (defaults: see the module docstring)."""

    dt: float = 0.1
    gain: float = 10.0
    """g: acceleration per N m of mean torque, m/s^2."""
    loss: float = 8.0
    """c: speed-proportional deceleration, 1/s."""
    torque_min: float = 0.0
    torque_max: float = 3.0
    w: float = 5.0
    """Tracking weight: standing still at a 2 m/s command costs 20 a step, the size of the robot's
    per-step rewards (-10 to -20 in results/thesis), so each core meets rewards of its usual scale."""
    v0_max: float = 2.5
    """Episodes start at a speed drawn from U(0, v0_max)."""
    episode_steps: int = 10

    @property
    def a(self) -> float:
        return 1.0 - self.loss * self.dt

    @property
    def b(self) -> float:
        return self.gain * self.dt


def optimal_torque(p: ProbeParams, v_cmd: jax.Array, v: jax.Array) -> jax.Array:
    """The deadbeat torque T* = (v_cmd - a v) / b, the optimal policy."""
    return (v_cmd - p.a * v) / p.b


def expert_torque(p: ProbeParams, e_v: jax.Array) -> jax.Array:
    """The suboptimal expert: T = e_v / (2 b), clipped to the torque limits."""
    return jnp.clip(e_v / (2.0 * p.b), p.torque_min, p.torque_max)


class ProbeEnv:
    """The probe task with the trainer's env interface; the speed lives in `info['speed']`."""

    observation_size = 6
    action_size = 4

    def __init__(self, params: ProbeParams | None = None):
        self.p = params or ProbeParams()

    @property
    def dt(self) -> float:
        return self.p.dt

    def torques(self, action: jax.Array) -> jax.Array:
        """Brax actions in [-1, 1] to the four clipped wheel torques."""
        span = self.p.torque_max - self.p.torque_min
        return jnp.clip(self.p.torque_min + (action + 1.0) * 0.5 * span, self.p.torque_min,
                        self.p.torque_max)

    def _obs(self, command: jax.Array, v: jax.Array, v_prev: jax.Array) -> jax.Array:
        zero = jnp.zeros(())
        return jnp.stack([command[0], command[1], command[0] - v, zero, (v - v_prev) / self.p.dt,
                          zero])

    def reset_to(self, rng: jax.Array, command: jax.Array) -> State:
        """Start at v ~ U(0, v0_max), at rest in the sense of a_v = 0, with the given command."""
        command = jnp.asarray(command, jnp.float32)
        v = jax.random.uniform(rng, (), maxval=self.p.v0_max)
        zero = jnp.zeros(())
        info = {"command": command, "speed": v, "torques": jnp.zeros(4),
                "steps": jnp.zeros((), jnp.int32), "truncation": zero}
        return State(None, self._obs(command, v, v), zero, zero, {"abs_e_v": jnp.abs(command[0] - v)},
                     info)

    def step(self, state: State, action: jax.Array) -> State:
        """One control step of the leaky point mass; truncates after `episode_steps`."""
        torques = self.torques(action)
        info = state.info
        v = info["speed"]
        v_next = self.p.a * v + self.p.b * torques.mean()
        e_v = info["command"][0] - v_next
        steps = info["steps"] + 1
        truncated = (steps >= self.p.episode_steps).astype(jnp.float32)
        info = {**info, "speed": v_next, "torques": torques, "steps": steps, "truncation": truncated}
        return state.replace(obs=self._obs(info["command"], v_next, v), reward=-self.p.w * e_v**2,
                             done=truncated, metrics={"abs_e_v": jnp.abs(e_v)}, info=info)

    def expert_action(self, obs: jax.Array) -> jax.Array:
        """The expert's torque on all four wheels, as brax actions."""
        t = expert_torque(self.p, obs[..., 2])
        a = 2.0 * (t - self.p.torque_min) / (self.p.torque_max - self.p.torque_min) - 1.0
        return jnp.broadcast_to(a[..., None], a.shape + (4,))
