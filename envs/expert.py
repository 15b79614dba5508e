"""The low-fidelity expert P-controller of thesis eq. 4.1 (SPEC §4)."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .params import RobotParams, TaskParams


def expert_torques(obs: jax.Array, robot: RobotParams, task: TaskParams) -> jax.Array:
    """Wheel torques [fl, rl, fr, rr] from the observation's errors; pure and vmappable.

    T_left/right = K_p m e_v / dt -/+ K_omega J e_omega / dt, clipped to the torque limits.
    """
    e_v, e_omega = obs[..., 2], obs[..., 3]
    dt = robot.control_dt
    drive = task.expert_kp * robot.mass * e_v / dt
    turn = task.expert_komega * robot.yaw_inertia * e_omega / dt
    left, right = drive - turn, drive + turn
    torques = jnp.stack([left, left, right, right], axis=-1)
    return jnp.clip(torques, robot.torque_min, robot.torque_max)
