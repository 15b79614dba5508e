"""Sim-to-sim: the episode from rest of `envs.bound.episode_from_rest`, run in native C MuJoCo
(`mujoco.mj_step` on the env's MJCF) with solver settings MJX does not use, and a table of how far
a policy's tracking moves between the two.

    python -m kamma_jax.envs.native                    # the Controller on the SPEC §7 ramp, every setting
    python -m kamma_jax.envs.native --friction 0.05    # the same where the tyres slide
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from . import bound
from .model import mj_model
from .params import RobotParams, TaskParams
from .skid_steer import SkidSteerEnv, action_to_torques, chassis_motion, integrate_errors, observation


@dataclass(frozen=True)
class SolverSettings:
    """Native MuJoCo options for one comparison; None keeps the env's (= MJX's) value."""

    name: str = "as MJX"
    iterations: int | None = None
    ls_iterations: int | None = None
    cone: str | None = None
    noslip_iterations: int = 0
    timestep_scale: float = 1.0
    wheel_geom: str | None = None

    def robot(self, robot: RobotParams) -> RobotParams:
        """`robot` with these overrides, validated by RobotParams (the physics rate must stay a
        multiple of the control rate)."""
        hz = robot.physics_hz / self.timestep_scale
        if self.timestep_scale <= 0 or not hz.is_integer():
            raise ValueError(f"solver settings {self.name!r}: timestep_scale {self.timestep_scale} must "
                             f"divide the physics rate {robot.physics_hz} Hz into whole Hz")
        if self.noslip_iterations < 0:
            raise ValueError(f"solver settings {self.name!r}: noslip_iterations must be >= 0")
        keep = {"solver_iterations": self.iterations, "ls_iterations": self.ls_iterations,
                "friction_cone": self.cone, "wheel_geom": self.wheel_geom}
        return dataclasses.replace(robot, physics_hz=int(hz),
                                   **{k: v for k, v in keep.items() if v is not None})


SETTINGS = (
    SolverSettings(),
    SolverSettings("Newton 100 / ls 50 (MuJoCo's iterations)", iterations=100, ls_iterations=50),
    SolverSettings("100 / 50 + noslip 10", iterations=100, ls_iterations=50, noslip_iterations=10),
    SolverSettings("MuJoCo defaults: 100 / 50, pyramidal", iterations=100, ls_iterations=50,
                   cone="pyramidal"),
    SolverSettings("pyramidal cone", cone="pyramidal"),
    SolverSettings("cylinder wheels", wheel_geom="cylinder"),
    SolverSettings("300 Hz (timestep x 2)", timestep_scale=2.0),
    SolverSettings("1200 Hz (timestep x 0.5)", timestep_scale=0.5),
)
"""The settings of the PHYSICS.md table."""


@functools.partial(jax.jit, static_argnames="dt")
def _observe(qpos: jax.Array, qvel: jax.Array, cmd: jax.Array, speed: jax.Array, yaw_rate: jax.Array,
             dt: float) -> tuple[jax.Array, jax.Array, jax.Array]:
    """The env's observation, speed and yaw rate from native state (in float32, as MJX has them)."""
    new_speed, new_yaw, _ = chassis_motion(qpos, qvel)
    return observation(cmd, new_speed, new_yaw, speed, yaw_rate, dt), new_speed, new_yaw


_torques = jax.jit(action_to_torques, static_argnums=1)


def episode_from_rest(env: SkidSteerEnv, policy: Callable[[np.ndarray], np.ndarray], command: float,
                      steps: int, settings: SolverSettings = SolverSettings(), heading: float | None = None
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Speed (steps,), torques (steps, 4) and yaw rate (steps,) after each control step, as
    `envs.bound.episode_from_rest` gives for MJX: same start state (its reset key; or `heading`
    in rad), observation, action mapping and control step, but `mujoco.mj_step` in float64 with
    `settings`.

    `policy` maps a numpy observation to a brax action in [-1, 1]^d. Nominal physics and no
    observation noise: the env's randomisation must be off and its noise zero to compare."""
    if env.randomization.enabled:
        raise ValueError("native episodes simulate the nominal robot; pass an env with randomisation off")
    robot = settings.robot(env.robot)
    model = mj_model(robot)
    model.opt.noslip_iterations = settings.noslip_iterations
    data = mujoco.MjData(model)
    cmd = jnp.array([command, 0.0], jnp.float32)
    key = jax.random.PRNGKey(bound.EPISODE_SEED)
    start = env.reset_to(key, cmd) if heading is None else env.reset_at(key, cmd, jnp.float32(heading))
    data.qpos[:] = np.asarray(start.pipeline_state.qpos)
    obs, speed, yaw_rate = np.asarray(start.obs), jnp.float32(0.0), jnp.float32(0.0)
    integral = start.info["error_integral"]
    out = []
    for _ in range(steps):
        torques = np.asarray(_torques(jnp.asarray(policy(obs), jnp.float32), env.robot))
        data.ctrl[:] = torques
        for _ in range(robot.substeps):
            mujoco.mj_step(model, data)
        obs, speed, yaw_rate = _observe(data.qpos, data.qvel, cmd, speed, yaw_rate, robot.control_dt)
        integral = integrate_errors(integral, obs, env.task, robot.control_dt)
        obs = np.asarray(env.with_extras(obs, jnp.asarray(torques), integral))
        out.append((float(speed), torques, float(yaw_rate)))
    speeds, torques, yaw = zip(*out, strict=True)
    return np.array(speeds), np.stack(torques), np.array(yaw)


def mjx_speeds(env: SkidSteerEnv, policy: Callable[[jax.Array], jax.Array], commands: np.ndarray,
               steps: int) -> np.ndarray:
    """MJX speeds (len(commands), steps) of `envs.bound.episode_from_rest`, one compiled vmap."""
    run = jax.jit(jax.vmap(lambda c: bound.episode_from_rest(env, policy, c, steps)[0]))
    return np.asarray(run(jnp.asarray(commands, jnp.float32)))


def compare(env: SkidSteerEnv, policy: Callable[[jax.Array], jax.Array], commands: np.ndarray,
            reference: np.ndarray, settings: Sequence[SolverSettings] = SETTINGS) -> list[dict]:
    """Per setting: mean tracking error |v_cmd - v| of `policy` (a jax function, run jitted on
    numpy observations) in native MuJoCo and in MJX (`reference`, from `mjx_speeds`) over
    `commands`, the largest per-step speed difference between the two, and the native speeds
    (len(commands), steps)."""
    commands = np.asarray(commands)
    steps = reference.shape[1]
    jitted = jax.jit(policy)
    rows = []
    for s in settings:
        native = np.stack([episode_from_rest(env, lambda o: np.asarray(jitted(o)), float(c), steps, s)[0]
                           for c in commands])
        rows.append({"setting": s.name,
                     "native_error": float(np.abs(commands[:, None] - native).mean()),
                     "mjx_error": float(np.abs(commands[:, None] - reference).mean()),
                     "max_speed_diff": float(np.abs(native - reference).max()),
                     "speeds": native})
    return rows


def main() -> None:
    """Print the table for the Controller on the SPEC §7 ramp."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--commands", type=int, default=50, help="speed commands in linspace(1, 2, n)")
    ap.add_argument("--friction", type=float, default=RobotParams().friction, help="robot.friction")
    args = ap.parse_args()
    env = SkidSteerEnv(RobotParams(friction=args.friction), TaskParams(action_dim=4))
    commands = np.linspace(1.0, 2.0, args.commands)
    reference = mjx_speeds(env, env.expert_action, commands, env.robot.episode_steps)
    print(f"Controller on linspace(1, 2, {args.commands}), {env.robot.episode_steps} steps from rest, "
          f"friction {args.friction}")
    print("| native setting | tracking error native | tracking error MJX | difference | "
          "max per-step |v_native - v_MJX| |")
    print("|---|---|---|---|---|")
    for r in compare(env, env.expert_action, commands, reference):
        print(f"| {r['setting']} | {r['native_error']:.4f} | {r['mjx_error']:.4f} | "
              f"{r['native_error'] - r['mjx_error']:+.4f} | {r['max_speed_diff']:.2e} |")


if __name__ == "__main__":
    main()
