"""Sim-to-sim of trained policies: each saved policy of a run and the Controller driven from rest
in MJX and in native C MuJoCo with solver settings MJX does not use (`envs.native.SETTINGS`).

    python -m kamma_jax.sim2sim RUN_DIR [--commands 20]

Writes RUN_DIR/sim2sim.json (per policy and setting: tracking error in MuJoCo and in MJX, the
largest per-step speed difference, and speed traces of three commands), sim2sim.md (per variant,
mean over its seeds) and sim2sim.png (speed traces, MJX against MuJoCo's defaults). A policy that
tracks well only in MJX exploits its solver shortcuts (4 Newton iterations, sphere wheels).
"""

from __future__ import annotations

import sys
from argparse import ArgumentParser
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from kamma_jax import policy as policy_lib
from kamma_jax.envs import bound, native
from kamma_jax.errors import finish, run_command
from kamma_jax.evaluate import ramp_commands
from kamma_jax.rundir import RunDir, write_json, write_text

CONTROLLER = "controller"
TRACE_SETTING = "MuJoCo defaults: 100 / 50, pyramidal"
"""The native setting whose traces sim2sim.png shows beside MJX's (MuJoCo as a user runs it)."""


def _trace_rows(commands: np.ndarray) -> list[int]:
    """Indices of the lowest, middle and highest command (the traces kept)."""
    return sorted({0, len(commands) // 2, len(commands) - 1})


def run_sim2sim(run_dir: str | Path, n_commands: int) -> dict[str, Any]:
    """Compare every saved policy of `run_dir` and the Controller; write the three files."""
    run = RunDir(run_dir)
    commands = ramp_commands((1.0, 2.0, n_commands))
    policies = policy_lib.load_all(run_dir)
    first = policies[0]
    env = first.env  # the robot the policies were measured on (a DR run's: the nominal one)
    steps, keep = env.robot.episode_steps, _trace_rows(commands)
    # one compiled MJX rollout for all agents: their parameters are an argument
    mjx_run = jax.jit(jax.vmap(lambda p, c: bound.episode_from_rest(
        env, lambda o: first.apply(p, o), c, steps)[0], in_axes=(None, 0)))
    cmds = jnp.asarray(commands, jnp.float32)

    def compared(act: Any, reference: np.ndarray) -> dict[str, Any]:
        rows = native.compare(env, act, commands, reference)
        traces = {"MJX": reference[keep].tolist(),
                  **{r["setting"]: r.pop("speeds")[keep].tolist() for r in rows}}
        return {"settings": rows, "traces": traces}

    results = {CONTROLLER: compared(env.expert_action,
                                    native.mjx_speeds(env, env.expert_action, commands, steps))}
    print(f"{CONTROLLER}: done", file=sys.stderr)
    for pi in policies:
        results[pi.label] = compared(lambda o, p=pi.params: first.apply(p, o),
                                     np.asarray(mjx_run(pi.params, cmds)))
        print(f"{pi.label}: done", file=sys.stderr)
    payload = {"commands": commands.tolist(), "trace_commands": commands[keep].tolist(),
               "control_dt": env.robot.control_dt, "policies": results}
    write_json(run.root / "sim2sim.json", payload)
    write_text(run.root / "sim2sim.md", table(payload))
    figure(payload, run.root / "sim2sim.png")
    return payload


def _variant(label: str) -> str:
    return label.split("/")[0]


def table(payload: dict[str, Any]) -> str:
    """Per variant (mean over seeds) and setting: MuJoCo and MJX tracking error, their difference,
    and the largest per-step speed difference over the variant's seeds."""
    groups: dict[str, list[dict[str, Any]]] = {}
    for label, res in payload["policies"].items():
        groups.setdefault(_variant(label), []).append(res)
    lines = [f"Tracking error from rest on linspace(1, 2, {len(payload['commands'])}) m/s, "
             "native C MuJoCo against MJX (mean over a variant's seeds).", "",
             "| policy | seeds | native setting | tracking error MuJoCo | tracking error MJX | "
             "difference | max per-step abs(v_MuJoCo - v_MJX) |", "|---|---|---|---|---|---|---|"]
    for name, runs in groups.items():
        for k, row in enumerate(runs[0]["settings"]):
            nat = np.mean([r["settings"][k]["native_error"] for r in runs])
            mjx = np.mean([r["settings"][k]["mjx_error"] for r in runs])
            worst = max(r["settings"][k]["max_speed_diff"] for r in runs)
            lines.append(f"| {name} | {len(runs)} | {row['setting']} | {nat:.4f} | {mjx:.4f} | "
                         f"{nat - mjx:+.4f} | {worst:.2e} m/s |")
    return "\n".join(lines) + "\n"


def figure(payload: dict[str, Any], path: Path) -> None:
    """Speed traces of the Controller and each variant's first seed: MJX solid, MuJoCo dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    firsts: dict[str, str] = {}
    for label in payload["policies"]:
        firsts.setdefault(_variant(label), label)
    cmds = payload["trace_commands"]
    fig, axes = plt.subplots(1, len(cmds), figsize=(4.5 * len(cmds), 3.6), sharey=True)
    for j, (ax, c) in enumerate(zip(np.atleast_1d(axes), cmds, strict=True)):
        for n, label in enumerate(firsts.values()):
            tr = payload["policies"][label]["traces"]
            t = payload["control_dt"] * np.arange(1, len(tr["MJX"][j]) + 1)
            line, = ax.plot(t, tr["MJX"][j], lw=1.4, label=f"{label} MJX", color=f"C{n}")
            ax.plot(t, tr[TRACE_SETTING][j], "--", lw=1.2, color=line.get_color(),
                    label=f"{label} MuJoCo")
        ax.axhline(c, color="k", lw=0.6)
        ax.set_title(f"v_cmd = {c:.2f} m/s")
        ax.set_xlabel("time (s)")
    np.atleast_1d(axes)[0].set_ylabel("forward speed (m/s)")
    np.atleast_1d(axes)[-1].legend(fontsize=6, loc="lower right")
    fig.suptitle(f"MJX (solid) and native MuJoCo, {TRACE_SETTING} (dashed)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = ArgumentParser(prog="python -m kamma_jax.sim2sim",
                        description="Drive a run's saved policies and the Controller from rest in "
                                    "MJX and in native MuJoCo under other solver settings; writes "
                                    "RUN_DIR/sim2sim.json, .md and .png.")
    ap.add_argument("run_dir")
    ap.add_argument("--commands", type=int, default=20,
                    help="speed commands in linspace(1, 2, N) (default 20; SPEC §7 uses 50)")
    args = ap.parse_args(argv)
    if args.commands < 1:
        ap.error(f"--commands must be >= 1, got {args.commands}")
    payload = run_sim2sim(args.run_dir, args.commands)
    print(table(payload) + f"wrote sim2sim.json, sim2sim.md and sim2sim.png to {args.run_dir}")
    return 0


if __name__ == "__main__":
    finish(run_command(main))
