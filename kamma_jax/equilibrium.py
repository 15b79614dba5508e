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
                torque_inputs: bool = False) -> dict[str, float]:
    """Settling error e*, gain dT/de at e* and feed-forward error at one command; `torque` maps
    observations (n, 6) to wheel torques (n, 4), `hold` is the holding torque per m/s (c/R).
    With `torque_inputs` (a policy trained with task.obs_torques) the observation also holds the
    previous torques, set to the holding torque of each speed: a crossing is then a fixed point
    whose torque both holds the speed and repeats itself, and the gain is dT/de along those
    observations (the policy's own gain less c/R).
    e* is the stable crossing of T - hold·v nearest to e = 0, the one where the excess torque
    rises with the error (a larger error then accelerates the chassis back); NaN if none in
    +/-0.5 m/s. An unstable crossing nearer to 0 is one the speed runs away from."""
    zeros = np.zeros_like(ERRORS)
    holding = hold * (v_cmd - ERRORS)
    obs = np.stack([np.full_like(ERRORS, v_cmd), zeros, ERRORS, zeros, zeros, zeros], -1)
    if torque_inputs:
        obs = np.concatenate([obs, np.repeat(holding[:, None], 4, 1)], -1)
    t = np.asarray(torque(obs.astype(np.float32))).mean(-1)
    excess = t - holding
    cross = np.nonzero((excess[:-1] < 0) & (excess[1:] >= 0))[0]
    feed_forward = float(np.interp(0.0, ERRORS, t) - hold * v_cmd)
    if len(cross) == 0:
        return {"error": float("nan"), "gain": float("nan"), "feed_forward": feed_forward}
    i = int(cross[np.argmin(np.abs(ERRORS[cross]))])
    e = ERRORS[i] - excess[i] * (ERRORS[i + 1] - ERRORS[i]) / (excess[i + 1] - excess[i])
    lo, hi = max(i - 100, 0), min(i + 101, len(ERRORS) - 1)
    gain = (t[hi] - t[lo]) / (ERRORS[hi] - ERRORS[lo])
    return {"error": float(e), "gain": float(gain), "feed_forward": feed_forward}


def table(run_dir: str, commands: int) -> str:
    """One markdown block per agent of the run: the three rows over the commands."""
    v = np.linspace(1.0, 2.0, commands)
    lines = []
    for pi in policy.load_all(run_dir):
        hold = pi.cfg.robot.wheel_damping / pi.cfg.robot.wheel_radius
        rows = [equilibrium(pi.act, float(c), hold, pi.cfg.task.obs_torques) for c in v]
        lines += [f"### {pi.label}", "", "| v_cmd | " + " | ".join(f"{c:.2f}" for c in v) + " |",
                  "|---|" + "---|" * len(v)]
        for key, name, fmt in (("error", "e* (m/s)", "{:+.3f}"), ("gain", "gain (N·m per m/s)",
                               "{:.1f}"), ("feed_forward", "T(e=0) - hold (N·m)", "{:+.3f}")):
            lines.append(f"| {name} | " + " | ".join(fmt.format(r[key]) for r in rows) + " |")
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
