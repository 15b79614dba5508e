"""Calibration numbers for envs/PHYSICS.md: acceleration against the analytic value, solver and
wheel-shape accuracy, the friction cone with sliding tyres, the expert and the full-torque bound
on the SPEC §7 ramp, the randomised model's derived constants (simulated speed-up over real time
comes from benchmarks/env_throughput.py).

    python -m kamma_jax.envs.calibrate
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from . import (
    Randomization,
    RobotParams,
    SkidSteerEnv,
    TaskParams,
    episode_from_rest,
    full_torque_bound,
    native,
)
from .randomization import RANGES


def analytic_speed(p: RobotParams, torque: float, t: np.ndarray) -> np.ndarray:
    m_eff = p.mass + 4 * p.wheel_inertia / p.wheel_radius**2
    force, k = 4 * torque / p.wheel_radius, 4 * p.wheel_damping / p.wheel_radius**2
    if k == 0:
        return force / m_eff * t
    return force / k * (1 - np.exp(-k * t / m_eff))


def cone_section(p: RobotParams) -> None:
    """Sliding tyres (mu = 0.03, full torque) over start headings, both cones, MJX and native."""
    print("\n## Friction cone: full torque with sliding tyres (mu = 0.03), 2 s from rest")
    print(f"Coulomb: a = mu g, v(2 s) = {0.03 * 9.81 * 2:.4f} m/s at every heading, no yaw")
    headings = np.arange(0, 91, 15)
    print("| cone | " + " | ".join(f"v at {h} deg" for h in headings) + " | spread | max abs yaw rate | "
          "max abs MJX - native |")
    print("|---|" + "---|" * (len(headings) + 3))
    for cone in ("pyramidal", "elliptic"):
        e = SkidSteerEnv(dataclasses.replace(p, friction=0.03, friction_cone=cone), TaskParams(action_dim=4))
        v, w = sliding_run(e, np.deg2rad(headings))
        v_nat = np.array([native.episode_from_rest(e, lambda o: np.ones(4), 0.0, 20, heading=h)[0][-1]
                          for h in np.deg2rad(headings)])
        print(f"| {cone} | " + " | ".join(f"{x:.4f}" for x in v[:, -1]) + f" | {np.ptp(v[:, -1]):.2e} | "
              f"{np.abs(w).max():.2e} | {np.abs(v[:, -1] - v_nat).max():.2e} |")


def randomization_section(p: RobotParams) -> None:
    """What leaving body_invweight0 nominal costs: a randomised model against one compiled with
    the same parameters (MuJoCo recomputes its derived constants), 10 s at 1.5 N m."""
    print("\n## Randomisation: tree_replace'd model against a freshly compiled one, 10 s at 1.5 N m")
    ident = {name: (1.0, 1.0) for name in RANGES} | {"noise_v": (0.0, 0.0), "noise_omega": (0.0, 0.0)}
    heavy = {"mass": 2 * p.mass - 4 * p.wheel_mass, "yaw_inertia": p.yaw_inertia + p.chassis_yaw_inertia}
    cases = {"chassis mass x 2": ({"mass_scale": (2.0, 2.0)}, heavy),
             "wheel armature x 0.5": ({"inertia_scale": (0.5, 0.5)}, {"wheel_inertia": p.wheel_inertia / 2})}
    for name, (draw, fresh) in cases.items():
        rand = SkidSteerEnv(p, TaskParams(action_dim=4),
                            Randomization(enabled=True, latency_prob=0.0, **{**ident, **draw}))
        compiled = SkidSteerEnv(dataclasses.replace(p, **fresh), TaskParams(action_dim=4))
        v = [np.asarray(jax.jit(lambda e=e: episode_from_rest(e, lambda o: jnp.zeros(4), 1.5, 100))()[0])
             for e in (rand, compiled)]
        print(f"{name}: body_invweight0 of a wheel nominal {np.asarray(rand.sys.body_invweight0[2])}, "
              f"recomputed {np.asarray(compiled.sys.body_invweight0[2])}; max |dv| "
              f"{np.abs(v[0] - v[1]).max():.2e} m/s, v(10 s) {v[0][-1]:.4f} vs {v[1][-1]:.4f} m/s")


def sliding_run(env: SkidSteerEnv, headings: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Speed and yaw rate (len(headings), 20) over 2 s of full torque from rest at each heading."""
    def run(h):
        state = env.reset_at(jax.random.PRNGKey(0), jnp.array([1.5, 0.0]), h)

        def step(s, _):
            s = env.step(s, jnp.ones(4))
            return s, (s.info["speed"], s.info["yaw_rate"])
        return jax.lax.scan(step, state, None, length=20)[1]
    v, w = jax.jit(jax.vmap(run))(jnp.asarray(headings, jnp.float32))
    return np.asarray(v), np.asarray(w)


def main() -> None:
    p = RobotParams()
    env = SkidSteerEnv(p, TaskParams(action_dim=4))
    t = 0.1 * np.arange(1, 101)
    half = jax.jit(lambda: episode_from_rest(env, lambda o: jnp.zeros(4), 1.5, 100))
    v_half = np.asarray(half()[0])
    print("## Acceleration at 1.5 N m on every wheel")
    m_eff = p.mass + 4 * p.wheel_inertia / p.wheel_radius**2
    print(f"lossless analytic 4 tau / R / (m + 4 j / R^2) = {4 * 1.5 / p.wheel_radius / m_eff:.4f}"
          f" m/s^2 (m_eff = {m_eff:.1f} kg)")
    for sec in (1, 2, 5, 10):
        i = int(sec * 10) - 1
        print(f"v({sec} s): measured {v_half[i]:.4f}, analytic with damping "
              f"{analytic_speed(p, 1.5, t)[i]:.4f} m/s, ratio {v_half[i] / analytic_speed(p, 1.5, t)[i]:.4f}")
    print(f"mean acceleration over the first 2 s: measured {v_half[19] / 2:.4f} m/s^2, analytic "
          f"{analytic_speed(p, 1.5, t)[19] / 2:.4f} m/s^2")
    hold = p.wheel_damping * 2.0 / p.wheel_radius
    print(f"torque per wheel holding 2.0 m/s: c v / R = {hold:.3f} N m")

    print("\n## Solver and wheel shape: max |v - v_ref| over an episode, full torque and expert")
    ref = SkidSteerEnv(dataclasses.replace(p, solver_iterations=100, ls_iterations=50),
                       TaskParams(action_dim=4))
    cyl = SkidSteerEnv(dataclasses.replace(p, wheel_geom="cylinder"), TaskParams(action_dim=4))

    def speeds(e: SkidSteerEnv, policy: Callable[[jax.Array], jax.Array]) -> np.ndarray:
        return np.asarray(jax.jit(lambda: episode_from_rest(e, policy, 1.5, 100))()[0])

    def episode(e: SkidSteerEnv, full: bool) -> np.ndarray:
        return speeds(e, (lambda o: jnp.ones(4)) if full else e.expert_action)

    newton1 = SkidSteerEnv(dataclasses.replace(p, solver_iterations=1, ls_iterations=4),
                           TaskParams(action_dim=4))
    for name, e in (("sphere 4/8 vs sphere 100/50 (MuJoCo default)", env),
                    ("sphere 1/4 vs sphere 100/50", newton1),
                    ("cylinder 4/8 vs sphere 100/50", cyl)):
        d = [np.max(np.abs(episode(e, full) - episode(ref, full))) for full in (True, False)]
        print(f"{name}: full torque {d[0]:.2e} m/s, expert at 1.5 m/s {d[1]:.2e} m/s")
    front_only = jnp.array([1.0, -1.0, 1.0, -1.0])  # full torque on the front wheels only
    slide = [dataclasses.replace(p, friction=0.03, solver_iterations=i, ls_iterations=ls)
             for i, ls in ((100, 50), (4, 8), (1, 4))]
    v = [speeds(SkidSteerEnv(q, TaskParams(action_dim=4)), lambda o: front_only) for q in slide]
    print(f"sliding (mu 0.03, front wheels at full torque, rear free) vs 100/50: 4/8 "
          f"{np.max(np.abs(v[1] - v[0])):.2e} m/s, 1/4 {np.max(np.abs(v[2] - v[0])):.2e} m/s")

    cone_section(p)

    print("\n## Expert (Controller) and full-torque bound on the ramp linspace(1, 2, 50)")
    cmds = np.linspace(1.0, 2.0, 50)
    run = jax.jit(jax.vmap(lambda c: episode_from_rest(env, env.expert_action, c, 100)))
    speeds, torques, yaw, _ = (np.asarray(x) for x in run(jnp.asarray(cmds, jnp.float32)))
    err = np.abs(cmds[:, None] - speeds)
    smooth = np.sum(np.diff(torques, axis=1) ** 2, axis=-1).mean(1)
    bound = np.asarray(jax.jit(lambda c: full_torque_bound(env, c))(jnp.asarray(cmds)))
    print("| v_cmd | expert tracking error | expert smoothness | "
          "expert steady-state error (last 3 s) | full-torque bound |")
    print("|---|---|---|---|---|")
    for i, c in enumerate(cmds):
        print(f"| {c:.3f} | {err[i].mean():.4f} | {smooth[i]:.4f} | {err[i, -30:].mean():.4f} | "
              f"{bound[i]:.4f} |")
    print(f"| mean | {err.mean():.4f} | {smooth.mean():.4f} | {err[:, -30:].mean():.4f} | "
          f"{bound.mean():.4f} |")
    print(f"max |yaw rate| under the expert: {np.abs(yaw).max():.2e} rad/s")
    randomization_section(p)


if __name__ == "__main__":
    main()
