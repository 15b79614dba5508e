"""The reward-optimal policy of the straight-line task, by value iteration on the exact
longitudinal model: what tracking error a learner that maximises its own reward can reach.

    python -m kamma_jax.envs.optimum [--gamma 0.99 0.999] [--commands 50]

On a straight line (yaw command 0, equal torques; the cheapest way to a given drive force since
the reward charges the sum of squared torques) the robot without wheel slip is the linear system
m_eff dv/dt = 4 T / R - k v, exact in discrete time under the zero-order hold of one control step:
v' = a v + b T. The SPEC §3 reward r(v, T) = -w_track e'^2 - w_acc ((v' - v)/dt)^2 - 4 w_torque
T^2 + bonus [|e'| < eps_v] is a function of (v, T) alone, so the optimal stationary policy under
discount gamma (what a learner that bootstraps through truncation maximises) is a function of v.
Its SPEC §7 ramp tracking error lies above the full-torque bound: the torque the reward charges
is worth spending only while the error is large.
"""

from __future__ import annotations

from argparse import ArgumentParser
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .bound import STEADY_SECONDS
from .expert import expert_torques
from .params import RobotParams, TaskParams


class Grid(NamedTuple):
    """Speeds the value function is tabulated on and torques the maximisation searches (N m)."""

    speeds: np.ndarray
    torques: np.ndarray


def default_grid(robot: RobotParams, top_speed: float = 2.6, dv: float = 0.002,
                 dtorque: float = 0.01) -> Grid:
    """Speeds 0..top_speed in steps of dv, torques over the robot's limits in steps of dtorque."""
    n_t = int(round((robot.torque_max - robot.torque_min) / dtorque)) + 1
    return Grid(np.linspace(0.0, top_speed, int(round(top_speed / dv)) + 1),
                np.linspace(robot.torque_min, robot.torque_max, n_t))


def longitudinal_model(robot: RobotParams) -> tuple[float, float]:
    """(a, b) of v' = a v + b T over one control step, T on every wheel: wheel armature adds
    4 j / R^2 to the mass, joint damping d is a drag 4 d / R^2 on the chassis."""
    m_eff = robot.mass + 4 * robot.wheel_inertia / robot.wheel_radius**2
    k = 4 * robot.wheel_damping / robot.wheel_radius**2
    dt = robot.control_dt
    if k == 0:
        return 1.0, 4 * dt / (robot.wheel_radius * m_eff)
    a = float(np.exp(-k * dt / m_eff))
    return a, 4 / (robot.wheel_radius * k) * (1 - a)


def step_reward(v: np.ndarray, v_next: np.ndarray, torque: np.ndarray, v_cmd: np.ndarray,
                robot: RobotParams, task: TaskParams) -> np.ndarray:
    """r_env (SPEC §3) of one control step on the straight line, T on every wheel."""
    e = v_cmd - v_next
    return (-task.w_track * e**2 - task.w_acc * ((v_next - v) / robot.control_dt) ** 2
            - 4 * task.w_torque * torque**2 + task.bonus * (abs(e) < task.eps_v))


def optimal_policies(v_cmds: np.ndarray, gamma: float, robot: RobotParams, task: TaskParams,
                     grid: Grid, tolerance: float = 1e-3, max_sweeps: int = 5_000) -> np.ndarray:
    """Per command, the optimal torque at every grid speed (commands, speeds): relative value
    iteration from V = 0 until the span of a sweep's change is below tolerance (1 - gamma) /
    gamma, where the greedy policy is within `tolerance` of the optimal discounted return
    (Puterman 1994, §6.6.3). The span shrinks at the closed loop's settling rate (a few hundred
    sweeps), far faster than gamma^n. In float64: float32 cannot resolve that span where V
    spans thousands (a command of 1 m/s seen from 2.6 m/s)."""
    a, b = longitudinal_model(robot)
    threshold = tolerance * (1 - gamma) / gamma
    with jax.enable_x64(True):
        speeds, torques = jnp.asarray(grid.speeds), jnp.asarray(grid.torques)
        v_next = a * speeds[:, None] + b * torques[None, :]

        def one(v_cmd):
            reward = step_reward(speeds[:, None], v_next, torques[None, :], v_cmd, robot, task)

            def q(value):
                return reward + gamma * jnp.interp(v_next, speeds, value)

            def sweep(carry):
                n, value, _ = carry
                new = q(value).max(axis=1)
                change = new - value
                return n + 1, new - new.max(), change.max() - change.min()

            _, value, _ = jax.lax.while_loop(
                lambda c: (c[0] < max_sweeps) & (c[2] >= threshold), sweep,
                (0, jnp.zeros_like(speeds), jnp.asarray(jnp.inf)))
            return q(value).argmax(axis=1)

        best = jax.jit(jax.vmap(one))(jnp.asarray(v_cmds, jnp.float64))
    return grid.torques[np.asarray(best)]


def episodes(torque_of: Callable[[np.ndarray], np.ndarray], v_cmds: np.ndarray,
             robot: RobotParams) -> tuple[np.ndarray, np.ndarray]:
    """Speeds after each control step from rest and the torques applied (commands, steps) on
    the model, `torque_of` mapping the speeds of all commands to their torques."""
    a, b = longitudinal_model(robot)
    v = np.zeros(len(v_cmds))
    speeds, torques = [], []
    for _ in range(robot.episode_steps):
        torque = torque_of(v)
        v = a * v + b * torque
        speeds.append(v)
        torques.append(torque)
    return np.stack(speeds, axis=1), np.stack(torques, axis=1)


def ramp_episodes(policies: np.ndarray, v_cmds: np.ndarray, robot: RobotParams,
                  grid: Grid) -> tuple[np.ndarray, np.ndarray]:
    """`episodes` with each command under its policy row (linear between grid speeds)."""
    return episodes(lambda v: np.array([np.interp(x, grid.speeds, row)
                                        for x, row in zip(v, policies, strict=True)]),
                    v_cmds, robot)


def controller_episodes(v_cmds: np.ndarray, robot: RobotParams,
                        task: TaskParams) -> tuple[np.ndarray, np.ndarray]:
    """`episodes` under the expert (eq. 4.1) on straight-line observations (yaw 0, so its four
    torques are equal: the first is the model's T)."""
    def torque_of(v: np.ndarray) -> np.ndarray:
        obs = np.zeros((len(v), 6))
        obs[:, 0], obs[:, 2] = v_cmds, v_cmds - v
        return np.asarray(expert_torques(obs, robot, task), np.float64)[:, 0]

    return episodes(torque_of, v_cmds, robot)


def summary(speeds: np.ndarray, torques: np.ndarray, v_cmds: np.ndarray, robot: RobotParams,
            task: TaskParams) -> dict[str, float]:
    """Ramp means: tracking error, steady-state error (last 3 s), undiscounted return."""
    err = np.abs(v_cmds[:, None] - speeds)
    last = int(round(STEADY_SECONDS / robot.control_dt))
    prev = np.concatenate([np.zeros((len(v_cmds), 1)), speeds[:, :-1]], axis=1)
    ret = step_reward(prev, speeds, torques, v_cmds[:, None], robot, task).sum(axis=1)
    return {"tracking_error": float(err.mean()), "steady_state_error": float(err[:, -last:].mean()),
            "return": float(ret.mean())}


def main(argv: list[str] | None = None) -> None:
    parser = ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--gamma", type=float, nargs="+", default=[0.99, 0.999],
                        help="discounts (project default 0.99, thesis 0.999)")
    parser.add_argument("--commands", type=int, default=50, help="ramp commands in linspace(1, 2, N)")
    args = parser.parse_args(argv)
    robot, task = RobotParams(), TaskParams()
    grid, v_cmds = default_grid(robot), np.linspace(1.0, 2.0, args.commands)
    free = TaskParams(w_acc=0.0, w_torque=0.0, bonus=0.0)
    rows = {"Controller (eq. 4.1)": controller_episodes(v_cmds, robot, task)}
    for label, gamma, objective in ([("tracking only (the full-torque bound)", 0.99, free)]
                                    + [(f"SPEC §3 reward, gamma {g}", g, task) for g in args.gamma]):
        rows[label] = ramp_episodes(optimal_policies(v_cmds, gamma, robot, objective, grid),
                                    v_cmds, robot, grid)
    print(f"Optimal stationary policies on the longitudinal model, SPEC §7 ramp ({args.commands} "
          "commands, 1-2 m/s, from rest); return: undiscounted sum of r_env per episode\n")
    print("| policy | tracking error (m/s) | steady-state error (m/s) | return |")
    print("|---|---|---|---|")
    for label, (speeds, torques) in rows.items():
        s = summary(speeds, torques, v_cmds, robot, task)
        print(f"| {label} | {s['tracking_error']:.4f} | {s['steady_state_error']:.4f} | "
              f"{s['return']:.1f} |")


if __name__ == "__main__":
    main()
