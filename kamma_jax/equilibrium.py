"""Where a trained policy holds speed: its signed steady-state error, local gain and feed-forward
error per command, from the policy alone (no rollout).

    python -m kamma_jax.equilibrium RUN_DIR [--commands 11]

At cruise (a_v = 0, no yaw) the chassis holds v when the mean wheel torque equals the wheel
damping's c·v/R. The policy's torque T(v_cmd, e) at e = v_cmd - v therefore settles where
T(v_cmd, e) = c·(v_cmd - e)/R. Per command the table gives that error e* (> 0: slower than
commanded), the policy's gain dT/de there (the Controller's is K_p·m/dt = 8.75 N·m per m/s),
and T(v_cmd, 0) minus the holding torque (the feed-forward's error): e* ≈ offset / (gain + c/R).
A small gain turns a small feed-forward error into a large steady-state error
(docs/learning.md).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from kamma_jax import policy
from kamma_jax.errors import ArgumentParser, finish, run_command

ERRORS = np.linspace(-0.5, 0.5, 10001)
"""Speed errors searched, m/s (0.1 mm/s apart)."""


def equilibrium(torque: Callable[[np.ndarray], np.ndarray], v_cmd: float, hold: float,
                torque_inputs: bool = False, integral_limit: float | None = None) -> dict[str, float]:
    """Settling error e*, gain dT/de at e* and feed-forward error at one command; `torque` maps
    observations (n, 6) to wheel torques (n, 4), `hold` is the holding torque per m/s (c/R).
    With `torque_inputs` (a policy trained with task.obs_torques) the observation also holds the
    previous torques, set to the holding torque of each speed: a crossing is then a fixed point
    whose torque both holds the speed and repeats itself, and the gain is dT/de along those
    observations (the policy's own gain less c/R).
    With `integral_limit` (task.obs_error_integral's clip) the observation also holds the error
    integrals (yaw's 0). At each speed integral I the speed settles at e*(I), and the integral
    moves with e*'s sign from where it starts, I = 0: the fixed point is e* = 0 at the first
    I* in that direction where e*(I) changes sign (returned as "integral"); with none before
    the limit the integral winds up to there and e* is the one there. At a level with no e* the
    speed runs away from the command in the direction of the excess torque at e = 0, and the
    integral with it; a sign change next to such a level is placed where that excess torque
    changes sign, and with none the integral stops at the last level with an e*.
    e* is the stable crossing of T - hold·v nearest to e = 0, the one where the excess torque
    rises with the error (a larger error then accelerates the chassis back); NaN if none in
    +/-0.5 m/s. An unstable crossing nearer to 0 is one the speed runs away from."""

    def excess_torque(errors: np.ndarray, integral: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        zeros = np.zeros_like(errors)
        holding = hold * (v_cmd - errors)
        obs = np.stack([np.full_like(errors, v_cmd), zeros, errors, zeros, zeros, zeros], -1)
        if torque_inputs:
            obs = np.concatenate([obs, np.repeat(holding[:, None], 4, 1)], -1)
        if integral_limit is not None:
            obs = np.concatenate([obs, np.stack([np.broadcast_to(integral, errors.shape), zeros], -1)], -1)
        t = np.asarray(torque(obs.astype(np.float32))).mean(-1)
        return t, t - holding

    def nearest_rising(x: np.ndarray, excess: np.ndarray) -> float:
        cross = np.nonzero((excess[:-1] < 0) & (excess[1:] >= 0))[0]
        if len(cross) == 0:
            return float("nan")
        i = int(cross[np.argmin(np.abs(x[cross]))])
        return float(x[i] - excess[i] * (x[i + 1] - x[i]) / (excess[i + 1] - excess[i]))

    def settle(integral: float) -> dict[str, float]:
        t, excess = excess_torque(ERRORS, integral)
        e = nearest_rising(ERRORS, excess)
        feed_forward = float(np.interp(0.0, ERRORS, t) - hold * v_cmd)
        if not np.isfinite(e):
            return {"error": e, "gain": float("nan"), "feed_forward": feed_forward}
        pair, _ = excess_torque(np.array([e - 0.01, e + 0.01]), integral)
        return {"error": e, "gain": float((pair[1] - pair[0]) / 0.02), "feed_forward": feed_forward}

    if integral_limit is None:
        return settle(0.0)
    levels = np.linspace(-integral_limit, integral_limit, 101)
    results = [settle(float(i)) for i in levels]
    settled = np.array([r["error"] for r in results])
    ff = np.array([r["feed_forward"] for r in results])
    direction = np.where(np.isfinite(settled), np.sign(settled), -np.sign(ff))
    k = start = len(levels) // 2
    step = int(direction[start])
    if step == 0:
        return {**results[start], "integral": 0.0}
    while 0 <= k + step < len(levels) and direction[k + step] == step:
        k += step
    if 0 <= k + step < len(levels):
        lo, hi = sorted((k, k + step))
        y = settled if np.isfinite(settled[[lo, hi]]).all() else ff
        if y[lo] * y[hi] <= 0 and y[lo] != y[hi]:
            i_star = float(levels[lo] - y[lo] * (levels[hi] - levels[lo]) / (y[hi] - y[lo]))
            return {**settle(i_star), "error": 0.0, "integral": i_star}
    return {**results[k], "integral": float(levels[k])}


def table(run_dir: str, commands: int) -> str:
    """One markdown block per agent of the run: the three rows over the commands."""
    v = np.linspace(1.0, 2.0, commands)
    lines = []
    for pi in policy.load_all(run_dir):
        hold = pi.cfg.robot.wheel_damping / pi.cfg.robot.wheel_radius
        task = pi.cfg.task
        limit = task.error_integral_limit if task.obs_error_integral else None
        rows = [equilibrium(pi.act, float(c), hold, task.obs_torques, limit) for c in v]
        lines += [f"### {pi.label}", "", "| v_cmd | " + " | ".join(f"{c:.2f}" for c in v) + " |",
                  "|---|" + "---|" * len(v)]
        for key, name, fmt in (("error", "e* (m/s)", "{:+.3f}"), ("gain", "gain (N·m per m/s)",
                               "{:.1f}"), ("feed_forward", "T(e=0) - hold (N·m)", "{:+.3f}")):
            lines.append(f"| {name} | " + " | ".join(fmt.format(r[key]) for r in rows) + " |")
        if limit is not None:
            lines += ["| speed-error integral I* (m) | " + " | ".join(
                f"{r['integral']:+.3f}" for r in rows) + " |", "",
                "(static, from I = 0 with a_v = 0 and the yaw integral 0: a learned policy never "
                "sees e near 0 at I = 0, so where this disagrees with the ramp's steady-state "
                "error in eval.json, the rollout is right)"]
        errs = np.abs([r["error"] for r in rows])
        lines += ["", f"mean |e*| {np.nanmean(errs):.3f} m/s, median gain "
                  f"{np.nanmedian([r['gain'] for r in rows]):.1f} N·m per m/s", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = ArgumentParser(prog="python -m kamma_jax.equilibrium",
                        description="Signed steady-state error, gain and feed-forward error of "
                                    "every agent of a finished run, per command.")
    ap.add_argument("run_dir")
    ap.add_argument("--commands", type=int, default=11, help="commands in [1, 2] m/s")
    args = ap.parse_args(argv)
    if args.commands < 2:
        ap.error(f"--commands must be at least 2 (1.0 and 2.0 m/s), got {args.commands}")
    print(table(args.run_dir, args.commands))
    return 0


if __name__ == "__main__":
    finish(run_command(main))
