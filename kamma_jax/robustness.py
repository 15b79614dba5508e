"""Evaluation under shifted physics and commands: one shift, or the robustness suite.

    python -m kamma_jax.evaluate RUN_DIR --set robot.mass=30 [--set task.obs_noise_v=0.05 ...]
    python -m kamma_jax.evaluate RUN_DIR --suite robustness

A shift is a list of settings `group.FIELD=VALUE`: `robot.*` and `task.*` replace a field of the
run's `RobotParams` / `TaskParams`; `randomization.*` makes a fixed shift of a
`Randomization` field (a degenerate range low = high, with every other range at its identity,
so `randomization.torque_gain=0.9` is a 0.9 motor gain and `randomization.latency_prob=1` is one
step of action latency); `ramp=[LOW, HIGH]` replaces the 1-2 m/s ramp of SPEC §7 (still
train.eval_commands commands). The run's own training randomisation is off in every shift: a
shift is one fixed robot. The trained policies and the Controller (with the nominal robot's
gains: a fixed design, like the policy) drive the shifted robot from rest, as in SPEC §7. Each
shift writes RUN_DIR/eval_shift_NAME.json; the suite also writes robustness.json and robustness.md.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import yaml

from kamma_jax import config as C
from kamma_jax.envs import Randomization
from kamma_jax.envs.randomization import RANGES
from kamma_jax.errors import UserError
from kamma_jax.evaluate import _jsonable, episode_metrics, map_agents, ramp_commands, rollout, run_ramp
from kamma_jax.packs import LoadedRun, make_env
from kamma_jax.rundir import RunDir, write_json, write_text
from kamma_jax.stats import seed_means

Setting = tuple[str, Any]
FIXED = Randomization(enabled=True, mass_scale=(1.0, 1.0), friction_scale=(1.0, 1.0),
                      damping_scale=(1.0, 1.0), inertia_scale=(1.0, 1.0), torque_gain=(1.0, 1.0),
                      noise_v=(0.0, 0.0), noise_omega=(0.0, 0.0), latency_prob=0.0)
"""Randomisation on with every draw at its identity: the nominal robot, through the draw path."""
NOISE = 0.05
"""Observation noise std of the suite, in m/s and rad/s."""


@dataclass(frozen=True)
class Shift:
    """A named list of settings (see the module docstring)."""

    name: str
    settings: tuple[Setting, ...]


def parse_setting(text: str) -> Setting:
    """'group.FIELD=VALUE' (VALUE read as YAML) -> (key, value)."""
    key, sep, value = text.partition("=")
    if not sep:
        raise UserError(f"--set {text!r}: write it as group.FIELD=VALUE, e.g. robot.mass=30")
    return key.strip(), yaml.safe_load(value)


def shift_name(settings: tuple[Setting, ...]) -> str:
    """A file-name-safe name from the settings, e.g. 'robot.mass=30_ramp=0.5_2.5'."""
    text = re.sub(r"[\[\] ]", "", "_".join(f"{k}={v}" for k, v in settings))
    return re.sub(r"[^A-Za-z0-9.=+-]+", "_", text).strip("_")


def robustness_suite(cfg: C.ExperimentConfig) -> list[Shift]:
    """Nominal, mass ±20 %, friction 0.7 and 1.0, wheel damping x0.5 and x2, torque gain 0.9,
    observation noise, one step of action latency and a 0.5-2.5 m/s command ramp. The friction
    rows equal nominal on the straight ramp: its wheels slide only below friction ~0.04
    (envs/PHYSICS.md)."""
    r = cfg.robot
    return [Shift("nominal", ()),
            Shift("mass-20pct", (("robot.mass", 0.8 * r.mass),)),
            Shift("mass+20pct", (("robot.mass", 1.2 * r.mass),)),
            Shift("friction-0.7", (("robot.friction", 0.7),)),
            Shift("friction-1.0", (("robot.friction", 1.0),)),
            Shift("damping-x0.5", (("robot.wheel_damping", 0.5 * r.wheel_damping),)),
            Shift("damping-x2", (("robot.wheel_damping", 2.0 * r.wheel_damping),)),
            Shift("torque-gain-0.9", (("randomization.torque_gain", 0.9),)),
            Shift("obs-noise", (("task.obs_noise_v", NOISE), ("task.obs_noise_omega", NOISE))),
            Shift("latency-1-step", (("randomization.latency_prob", 1.0),)),
            Shift("ramp-0.5-2.5", (("ramp", [0.5, 2.5]),))]


SUITES = {"robustness": robustness_suite}


def shifted(cfg: C.ExperimentConfig, settings: tuple[Setting, ...]
            ) -> tuple[C.ExperimentConfig, tuple[float, float, int]]:
    """The run's config under `settings` (training randomisation off) and the command ramp."""
    groups: dict[str, dict[str, Any]] = {"robot": {}, "task": {}, "randomization": {}}
    ramp = run_ramp(cfg)
    for key, value in settings:
        if key == "ramp":
            if not (isinstance(value, list) and len(value) == 2):
                raise UserError(f"ramp must be [LOW, HIGH] in m/s, got {value!r}")
            ramp = (float(value[0]), float(value[1]), ramp[2])
            continue
        group, _, field = key.partition(".")
        base = {"robot": cfg.robot, "task": cfg.task, "randomization": FIXED}.get(group)
        if base is None or field not in base.__dataclass_fields__ or field == "enabled":
            raise UserError(f"--set {key}: not a setting; use robot.FIELD, task.FIELD, "
                            "randomization.FIELD or ramp (python train.py --help lists the fields)")
        groups[group][field] = (value, value) if group == "randomization" and field in RANGES else value
    try:
        robot = dataclasses.replace(cfg.robot, **groups["robot"])
        task = dataclasses.replace(cfg.task, **groups["task"])
        rand = dataclasses.replace(FIXED, **groups["randomization"]) if groups[
            "randomization"] else Randomization()
    except (ValueError, TypeError) as err:
        raise UserError(f"shift {shift_name(settings)}: {err}") from None
    return dataclasses.replace(cfg, robot=robot, task=task, randomization=rand), ramp


def evaluate_shift(run: LoadedRun, run_dir: str | Path, shift: Shift) -> dict[str, Any]:
    """Policies and Controller on the shifted robot; writes RUN_DIR/eval_shift_NAME.json.

    The Controller rides along as one more agent of the same rollout (one compiled program)."""
    cfg, ramp = shifted(run.cfg, shift.settings)
    env = make_env(cfg)
    cmds = jnp.asarray(ramp_commands(ramp), jnp.float32)
    n = len(run.labels)
    params = jax.tree.map(lambda x: jnp.concatenate([x, x[:1]]), (run.policy_params, run.specs))
    is_controller = jnp.arange(n + 1) == n

    def act(p: Any, controller: jax.Array, obs: jax.Array) -> jax.Array:
        return jnp.where(controller, run.env.expert_action(obs),
                         run.trainer.deterministic_action(p[0], p[1], obs))

    ep = jax.jit(lambda xs: map_agents(lambda x: rollout(
        env, lambda o: act(*x, o), cmds, cfg.robot.episode_steps), xs, len(cmds)))(
            (params, is_controller))
    rows = episode_metrics(ep, cmds[None], env.dt)
    out = {"shift": shift.name, "settings": dict(shift.settings), "run": run.cfg.name,
           "iterations": run.iterations, "labels": run.labels, "commands": np.asarray(cmds),
           "policy": {k: v[:n] for k, v in rows.items()},
           "controller": {k: v[n] for k, v in rows.items()},
           "summary": summary(rows["tracking_error"][:n], rows["tracking_error"][n])}
    payload = _jsonable(out)
    write_json(RunDir(run_dir).root / f"eval_shift_{shift.name}.json", payload)
    return payload


def summary(policy_err: np.ndarray, controller_err: np.ndarray) -> dict[str, float | int]:
    """Of per-episode tracking errors (agents, commands) and the Controller's (commands,): the
    mean over agents and commands (± std of the agents' means), the median and the worst agent,
    the Controller's mean, the ratio of the means, and how many agents are at or below the
    Controller (the per-seed reading a target like "on every seed" needs)."""
    per_agent = seed_means(policy_err)
    ctrl = float(np.mean(controller_err))
    return {"policy_tracking_error": float(per_agent.mean()),
            "policy_tracking_error_std": float(per_agent.std()),
            "policy_tracking_error_median": float(np.median(per_agent)),
            "policy_tracking_error_worst": float(per_agent.max()),
            "controller_tracking_error": ctrl,
            "ratio": float(per_agent.mean() / ctrl),
            "agents_at_or_below_controller": int(np.sum(per_agent <= ctrl))}


def table(results: list[dict[str, Any]]) -> str:
    """Markdown: shifts x (policy tracking error: mean ± std, median and worst agent; Controller;
    ratio of the means; agents at or below the Controller)."""
    lines = ["| shift | settings | policy tracking error (m/s) | median agent | worst agent | "
             "Controller (m/s) | ratio | agents ≤ Controller |",
             "|---|---|---|---|---|---|---|---|"]
    for r in results:
        s = r["summary"]
        settings = ", ".join(f"{k}={v}" for k, v in r["settings"].items()) or "-"
        n = len(r["labels"])
        lines.append(f"| {r['shift']} | {settings} | {s['policy_tracking_error']:.4f} ± "
                     f"{s['policy_tracking_error_std']:.4f} | "
                     f"{s['policy_tracking_error_median']:.4f} | "
                     f"{s['policy_tracking_error_worst']:.4f} | "
                     f"{s['controller_tracking_error']:.4f} | {s['ratio']:.3f} | "
                     f"{s['agents_at_or_below_controller']}/{n} |")
    return "\n".join(lines) + "\n"


def run_suite(run: LoadedRun, run_dir: str | Path, suite: str) -> list[dict[str, Any]]:
    """Every shift of `suite`; writes the per-shift files, robustness.json and robustness.md."""
    results = [evaluate_shift(run, run_dir, s) for s in SUITES[suite](run.cfg)]
    root = RunDir(run_dir).root
    write_json(root / f"{suite}.json", {"run": run.cfg.name, "labels": run.labels,
                                        "rows": [{"shift": r["shift"], "settings": r["settings"],
                                                  **r["summary"]} for r in results]})
    md = (f"# {suite}: {run.cfg.name}\n\nMean tracking error over the ramp and the run's "
          f"{len(run.labels)} agent(s) (± std over agents), the median and the worst agent's; "
          "ratio = policy mean / Controller.\n\n")
    write_text(root / f"{suite}.md", md + table(results))
    return results
