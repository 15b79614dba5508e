"""The skid-steer velocity-tracking task as a brax `Env` over MuJoCo MJX (SPEC §2–§3)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from brax import math as bmath
from brax.envs.base import Env, State
from mujoco import mjx

from .expert import expert_torques
from .model import mj_model
from .params import Randomization, RobotParams, TaskParams
from .randomization import randomized_model, sample

ENV_NAME = "skid_steer"
OBS_FIELDS = ("v_cmd", "omega_cmd", "e_v", "e_omega", "a_v", "a_omega")
"""Observation layout (SPEC §3)."""
TORQUE_FIELDS = ("torque_fl", "torque_rl", "torque_fr", "torque_rr")
"""The previous step's commanded torques that `task.obs_torques` appends to the observation."""
INTEGRAL_FIELDS = ("int_e_v", "int_e_omega")
"""The error integrals that `task.obs_error_integral` appends to the observation."""


def observation_fields(task: TaskParams) -> tuple[str, ...]:
    """The names of the observation's entries under `task`, in order."""
    return (OBS_FIELDS + (TORQUE_FIELDS if task.obs_torques else ())
            + (INTEGRAL_FIELDS if task.obs_error_integral else ()))


def integrate_errors(integral: jax.Array, obs: jax.Array, task: TaskParams, dt: float) -> jax.Array:
    """The error integrals (2,) after one control step whose SPEC §3 observation is `obs`:
    each error inside task.error_integral_band adds error·dt, the sum clipped to
    +/- task.error_integral_limit (conditional integration, against wind-up)."""
    errors = obs[2:4]
    step = jnp.where(jnp.abs(errors) < task.error_integral_band, errors * dt, 0.0)
    return jnp.clip(integral + step, -task.error_integral_limit, task.error_integral_limit)


def action_to_torques(action: jax.Array, robot: RobotParams) -> jax.Array:
    """Brax-convention action in [-1, 1]^d (d = 1, 2, 4) to clipped wheel torques [fl, rl, fr, rr]."""
    dim = action.shape[-1]
    if dim == 1:
        per_wheel = jnp.repeat(action, 4, axis=-1)
    elif dim == 2:
        per_wheel = jnp.repeat(action, 2, axis=-1)
    elif dim == 4:
        per_wheel = action
    else:
        raise ValueError(f"action has {dim} dimensions; the robot takes 1, 2 or 4")
    span = robot.torque_max - robot.torque_min
    torques = robot.torque_min + (per_wheel + 1.0) * 0.5 * span
    return jnp.clip(torques, robot.torque_min, robot.torque_max)


def torques_to_action(torques: jax.Array, robot: RobotParams, action_dim: int) -> jax.Array:
    """Wheel torques [fl, rl, fr, rr] to the brax action of `action_dim` that applies them.

    2D takes each side's mean and 1D the mean of all four, so exactly representable torque
    vectors (equal per side, or all equal) map back exactly.
    """
    if action_dim == 1:
        reduced = jnp.mean(torques, axis=-1, keepdims=True)
    elif action_dim == 2:
        reduced = jnp.stack([torques[..., :2].mean(-1), torques[..., 2:].mean(-1)], axis=-1)
    elif action_dim == 4:
        reduced = torques
    else:
        raise ValueError(f"action_dim must be 1, 2 or 4, got {action_dim}")
    span = robot.torque_max - robot.torque_min
    return jnp.clip(2.0 * (reduced - robot.torque_min) / span - 1.0, -1.0, 1.0)


def chassis_motion(qpos: jax.Array, qvel: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Forward speed in the heading frame, yaw rate, and the z component of the chassis up-axis."""
    quat = qpos[3:7]
    forward = bmath.rotate(jnp.array([1.0, 0.0, 0.0]), quat)[:2]
    heading = forward / jnp.maximum(jnp.linalg.norm(forward), 1e-6)
    speed = jnp.dot(qvel[:2], heading)
    # A free joint's angular velocity is in the body frame; rotate it to the world to get yaw.
    yaw_rate = bmath.rotate(qvel[3:6], quat)[2]
    up_z = bmath.rotate(jnp.array([0.0, 0.0, 1.0]), quat)[2]
    return speed, yaw_rate, up_z


def observation(command: jax.Array, speed: jax.Array, yaw_rate: jax.Array, prev_speed: jax.Array,
                prev_yaw_rate: jax.Array, dt: float) -> jax.Array:
    """[v_cmd, omega_cmd, e_v, e_omega, a_v, a_omega] (SPEC §3) from the (observed) motion."""
    return jnp.stack([command[0], command[1], command[0] - speed, command[1] - yaw_rate,
                      (speed - prev_speed) / dt, (yaw_rate - prev_yaw_rate) / dt])


def reward_terms(
    e_v: jax.Array, e_omega: jax.Array, a_v: jax.Array, a_omega: jax.Array,
    torques: jax.Array, task: TaskParams,
) -> dict[str, jax.Array]:
    """The four terms of r_env (SPEC §3); their sum is the environment reward."""
    inside = (jnp.abs(e_v) < task.eps_v) & (jnp.abs(e_omega) < task.eps_omega)
    return {
        "reward_track": -task.w_track * (e_v**2 + task.k_omega * e_omega**2),
        "reward_acc": -task.w_acc * (a_v**2 + a_omega**2),
        "reward_torque": -task.w_torque * jnp.sum(torques**2, axis=-1),
        "reward_bonus": task.bonus * inside.astype(jnp.float32),
    }


def start_heading(rng: jax.Array) -> jax.Array:
    """The heading in [-pi, pi) that `SkidSteerEnv.reset_to` draws from its key."""
    return jax.random.uniform(jax.random.split(rng)[0], (), minval=-jnp.pi, maxval=jnp.pi)


class SkidSteerEnv(Env):
    """Track a commanded (v, omega) with wheel torques; one control step = `substeps` MJX steps.

    With `randomization.enabled`, every reset draws per-env physics (`state.info["randomization"]`)
    and `step` simulates them; `info["torques"]` stays the commanded torques, `pipeline_state.ctrl`
    holds what reached the wheels (gain and latency applied). `info["privileged_obs"]` is the
    observation without sensor noise (same layout as `obs`), for a critic trained in simulation
    only (asymmetric actor-critic); a policy must never read it."""

    def __init__(self, robot: RobotParams | None = None, task: TaskParams | None = None,
                 randomization: Randomization | None = None, **kw):
        # brax.envs.get_environment passes keyword overrides; route them to the right dataclass.
        robot = robot or RobotParams()
        task = task or TaskParams()
        robot_keys = {k: v for k, v in kw.items() if k in RobotParams.__dataclass_fields__}
        task_keys = {k: v for k, v in kw.items() if k in TaskParams.__dataclass_fields__}
        unknown = set(kw) - set(robot_keys) - set(task_keys)
        if unknown:
            raise TypeError(f"unknown SkidSteerEnv parameters {sorted(unknown)}")
        self.robot = RobotParams(**{**robot.__dict__, **robot_keys})
        self.task = TaskParams(**{**task.__dict__, **task_keys})
        self.randomization = randomization or Randomization()
        self.mj_model = mj_model(self.robot)
        self._chassis = self.mj_model.body("chassis").id
        # This process's device: mjx's default, jax.devices()[0], is process 0's under
        # jax.distributed, and a program cannot close over another process's arrays.
        device = jax.local_devices()[0]
        self.sys = mjx.put_model(self.mj_model, device=device)
        self._init_data = mjx.make_data(self.mj_model, device=device)

    @property
    def observation_size(self) -> int:
        return len(observation_fields(self.task))

    @property
    def action_size(self) -> int:
        return self.task.action_dim

    @property
    def backend(self) -> str:
        return "mjx"

    @property
    def dt(self) -> float:
        """Seconds per control step."""
        return self.robot.control_dt

    def sample_command(self, rng: jax.Array) -> jax.Array:
        """(v_cmd, omega_cmd) uniform over the task's speed range, omega fixed."""
        v = jax.random.uniform(rng, (), minval=self.task.v_cmd_low, maxval=self.task.v_cmd_high)
        return jnp.stack([v, jnp.asarray(self.task.omega_cmd, jnp.float32)])

    def reset(self, rng: jax.Array) -> State:
        """Brax reset: from rest at a random heading with a command sampled from the task range."""
        rng, key = jax.random.split(rng)
        return self.reset_to(rng, self.sample_command(key))

    def reset_to(self, rng: jax.Array, command: jax.Array) -> State:
        """Reset from rest at a random heading (`start_heading(rng)`) with the given (v_cmd, omega_cmd)."""
        return self.reset_at(jax.random.split(rng)[1], command, start_heading(rng))

    def reset_at(self, rng: jax.Array, command: jax.Array, heading: jax.Array) -> State:
        """Reset from rest at `heading` (rad, about z) with the given (v_cmd, omega_cmd)."""
        quat = jnp.array([jnp.cos(heading / 2), 0.0, 0.0, jnp.sin(heading / 2)])
        qpos = self._init_data.qpos.at[3:7].set(quat)
        data = self._init_data.replace(qpos=qpos)
        command = jnp.asarray(command, jnp.float32)
        zero = jnp.zeros(())
        metrics = {k: zero for k in self._metric_names()}
        info = {
            "command": command,
            "speed": zero,
            "yaw_rate": zero,
            "torques": jnp.zeros(4),
            "error_integral": jnp.zeros(2),
            "steps": jnp.zeros((), jnp.int32),
            "truncation": zero,
        }
        if self.randomization.enabled:
            rng, key = jax.random.split(rng)
            info["randomization"] = sample(key, self.randomization)
        info["rng"] = rng
        obs = self.with_extras(jnp.stack([command[0], command[1], command[0], command[1], zero, zero]),
                               info["torques"], info["error_integral"])
        info["privileged_obs"] = obs
        return State(data, obs, zero, zero, metrics, info)

    def step(self, state: State, action: jax.Array) -> State:
        """Hold the action's torques for all substeps, then observe, reward and check the end."""
        torques = action_to_torques(action, self.robot)
        sys, ctrl, noise_v, noise_omega = self._physics(state.info, torques)
        data0 = state.pipeline_state.replace(ctrl=ctrl)

        def substep(data, _):
            return mjx.step(sys, data), None

        data, _ = jax.lax.scan(substep, data0, None, length=self.robot.substeps)
        speed, yaw_rate, up_z = chassis_motion(data.qpos, data.qvel)
        info = state.info
        dt = self.robot.control_dt
        command = info["command"]
        # The true motion's observation: the reward's errors and accelerations, and what a
        # privileged critic sees.
        privileged = observation(command, speed, yaw_rate, info["speed"], info["yaw_rate"], dt)
        e_v, e_omega, a_v, a_omega = privileged[2:]
        terms = reward_terms(e_v, e_omega, a_v, a_omega, torques, self.task)
        reward = sum(terms.values())

        rng, kv, kw = jax.random.split(info["rng"], 3)
        seen_speed = speed + noise_v * jax.random.normal(kv)
        seen_yaw = yaw_rate + noise_omega * jax.random.normal(kw)
        obs = observation(command, seen_speed, seen_yaw, info["speed"], info["yaw_rate"], dt)
        # The integrals are the policy's own state, built from what it sees: the privileged
        # observation carries the same values.
        integral = integrate_errors(info["error_integral"], obs, self.task, dt)
        obs = self.with_extras(obs, torques, integral)
        privileged = self.with_extras(privileged, torques, integral)

        steps = info["steps"] + 1
        xy = data.qpos[:2]
        terminated = (up_z < self.robot.flip_cos) | jnp.any(jnp.abs(xy) > self.robot.arena_half_size)
        truncated = (steps >= self.robot.episode_steps) & ~terminated
        done = (terminated | truncated).astype(jnp.float32)
        # Keep keys that brax wrappers add to the metrics (the pytree must not change shape).
        metrics = {**state.metrics, **terms, "speed": speed, "yaw_rate": yaw_rate,
                   "abs_e_v": jnp.abs(e_v), "terminated": terminated.astype(jnp.float32)}
        info = {**info, "speed": speed, "yaw_rate": yaw_rate, "torques": torques, "error_integral": integral,
                "steps": steps, "truncation": truncated.astype(jnp.float32), "rng": rng,
                "privileged_obs": privileged}
        return state.replace(pipeline_state=data, obs=obs, reward=reward, done=done,
                             metrics=metrics, info=info)

    def with_extras(self, obs: jax.Array, torques: jax.Array, integral: jax.Array) -> jax.Array:
        """The SPEC §3 observation `obs`, followed by the commanded `torques` if task.obs_torques
        and the error `integral` if task.obs_error_integral."""
        extras = ([torques] if self.task.obs_torques else []) + (
            [integral] if self.task.obs_error_integral else [])
        return jnp.concatenate([obs, *extras]) if extras else obs

    def _physics(self, info: dict, torques: jax.Array
                 ) -> tuple[mjx.Model, jax.Array, float | jax.Array, float | jax.Array]:
        """Model, wheel torques and observation noise stds of this step: nominal, or the episode's draw."""
        noise_v, noise_omega = self.task.obs_noise_v, self.task.obs_noise_omega
        if not self.randomization.enabled:
            return self.sys, torques, noise_v, noise_omega
        draw = info["randomization"]
        applied = jnp.where(draw["latency"] > 0, info["torques"], torques)
        return (randomized_model(self.sys, draw, self._chassis), draw["torque_gain"] * applied,
                jnp.hypot(noise_v, draw["noise_v"]), jnp.hypot(noise_omega, draw["noise_omega"]))

    @staticmethod
    def _metric_names() -> tuple[str, ...]:
        return ("reward_track", "reward_acc", "reward_torque", "reward_bonus", "speed",
                "yaw_rate", "abs_e_v", "terminated")

    def expert_action(self, obs: jax.Array) -> jax.Array:
        """The expert P-controller's torques (SPEC §4) as a brax action of this env."""
        return torques_to_action(expert_torques(obs, self.robot, self.task), self.robot,
                                 self.task.action_dim)
