"""Raw environment rollout (constant action, no learning): physics and control steps/s per env
count. This is the ceiling no trainer can beat.

    python -m benchmarks.env_throughput --envs 1 16 256 --steps 5          # CPU, small
    python -m benchmarks.env_throughput --envs 256 1024 4096 16384 65536     # GPU, full
"""

from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp

from benchmarks.common import report, timed
from kamma_jax.envs import RobotParams, SkidSteerEnv, TaskParams


def rollout_fn(env: SkidSteerEnv, num_envs: int, steps: int):
    """Jitted: `steps` control steps of `num_envs` envs at constant half torque."""
    action = jnp.zeros((num_envs, env.action_size))
    step = jax.vmap(env.step)

    @jax.jit
    def run(state):
        return jax.lax.scan(lambda s, _: (step(s, action), None), state, None, length=steps)[0]

    state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), num_envs))
    return lambda: run(state).obs


def measure(robot: RobotParams, envs: list[int], steps: int, repeats: int) -> list[dict]:
    env = SkidSteerEnv(robot, TaskParams())
    rows = []
    for n in envs:
        first, sec = timed(rollout_fn(env, n, steps), repeats)
        control = n * steps / sec
        rows.append({"wheels": robot.wheel_geom, "solver": f"{robot.solver_iterations}/"
                     f"{robot.ls_iterations}", "envs": n, "ms_per_control_step": 1e3 * sec / steps,
                     "control_steps_per_s": control,
                     "physics_steps_per_s": control * robot.substeps, "compile_s": first - sec})
        print(rows[-1], flush=True)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--envs", type=int, nargs="+", default=[1, 16, 256])
    ap.add_argument("--steps", type=int, default=10, help="control steps per timed call")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--variants", nargs="+", default=["sphere:4:8"],
                    help="wheel_geom:solver_iterations:ls_iterations, e.g. cylinder:100:50")
    ap.add_argument("--json", help="write the rows here")
    args = ap.parse_args()
    rows = []
    for v in args.variants:
        geom, it, ls = v.split(":")
        robot = RobotParams(wheel_geom=geom, solver_iterations=int(it), ls_iterations=int(ls))
        rows += measure(robot, args.envs, args.steps, args.repeats)
    report("raw rollout", rows, ["wheels", "solver", "envs", "ms_per_control_step",
                                 "physics_steps_per_s", "control_steps_per_s", "compile_s"],
           args.json)


if __name__ == "__main__":
    main()
