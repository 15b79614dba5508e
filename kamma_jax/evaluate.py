"""The evaluation protocol of SPEC §7, jitted over all seeds and all ramp commands at once.

    python -m kamma_jax.evaluate RUN_DIR      # writes RUN_DIR/eval.json
    python -m kamma_jax.evaluate RUN_DIR --set robot.mass=30 | --suite robustness
                                              # shifted physics: see kamma_jax.robustness
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from kamma_jax import distributed
from kamma_jax.envs import STEADY_SECONDS, Episode, episode_from_rest, full_torque_bound
from kamma_jax.errors import ArgumentParser, finish, run_command
from kamma_jax.packs import LoadedRun, load_run, measured_env
from kamma_jax.rundir import RunDir, write_json
from kamma_jax.trainer import agent_map, blocked_vmap

RAMP = (1.0, 2.0, 50)
"""Evaluation commands: linspace(1.0, 2.0, 50) m/s, yaw rate 0."""
METRICS = ("tracking_error", "smoothness", "steady_state_error", "rise_time", "env_return")
LAST_ACTOR = ("tracking_error", "smoothness", "steady_state_error")
"""What eval.json's "last_actor" holds per agent and command where policies are averaged
(`agent.policy_average_steps`): the online actor's metrics, beside the shipped average's."""
RISE_FRACTION = 0.05
CPU_EPISODES_PER_BLOCK = 256
"""On the CPU, rollouts of many agents go in blocks of at most this many episodes. MJX's solver
factors its Hessian with a batched LAPACK Cholesky; jaxlib 0.10.2 fans a large batch out over
XLA:CPU's thread pool and waits on that same pool, so once every worker waits the rollout hangs
at 0 % CPU (20 agents x 50 commands did on 2 cores, 12 x 50 did not; docs/training.md)."""


def ramp_commands(ramp: tuple[float, float, int] = RAMP) -> np.ndarray:
    """The evaluation speeds: linspace(low, high, n) of `ramp` (default SPEC §7's 50)."""
    return np.linspace(*ramp)


def run_ramp(cfg: Any) -> tuple[float, float, int]:
    """SPEC §7's ramp with the config's number of commands (train.eval_commands)."""
    return (RAMP[0], RAMP[1], cfg.train.eval_commands)


def rollout(env: Any, policy: Callable[[jax.Array], jax.Array], commands: jax.Array,
            steps: int) -> Episode:
    """One episode per command from rest (fields (n, steps, ...)); `policy` maps one observation
    to the env's brax action; no noise, no expert."""
    return jax.vmap(lambda c: episode_from_rest(env, policy, c, steps))(commands)


def map_agents(fn: Callable[[Any], Any], xs: Any, episodes_per_agent: int) -> Any:
    """`vmap(fn)` over the leading agent axis of `xs`; on the CPU a loop over equal blocks of
    agents of at most CPU_EPISODES_PER_BLOCK episodes (CPU_EPISODES_PER_BLOCK's hang), the last
    block padded with copies of the first agent, so every block is one batch shape: one program,
    and the numbers of a vmap of that many agents."""
    agents = jax.tree.leaves(xs)[0].shape[0]
    block = max(1, CPU_EPISODES_PER_BLOCK // episodes_per_agent)
    if jax.default_backend() != "cpu" or block >= agents:
        return jax.vmap(fn)(xs)
    pad = jnp.zeros(-(-agents // block) * block - agents, jnp.int32)
    idx = jnp.concatenate([jnp.arange(agents), pad])
    out = blocked_vmap(fn, block)(jax.tree.map(lambda x: x[idx], xs))
    return jax.tree.map(lambda y: y[:agents], out)


def episode_metrics(ep: Episode, commands: Any, dt: float) -> dict[str, np.ndarray]:
    """Per episode of `ep` (leading axes shared with `commands`, broadcast): tracking error,
    smoothness, steady-state error (last 3 s), rise time (s) and the environment return
    (undiscounted sum of r_env, the learners' own objective: it tells whether a policy that
    tracks worse than the Controller also scores worse on the reward).

    Rise time is the first time |v_cmd - v| <= 5 % of v_cmd, NaN when never reached.
    """
    commands, torques = np.asarray(commands), np.asarray(ep.torques)
    err = np.abs(commands[..., None] - np.asarray(ep.speed))
    last = max(1, int(round(STEADY_SECONDS / dt)))
    diffs = np.sum(np.diff(torques, axis=-2) ** 2, axis=-1)
    within = err <= RISE_FRACTION * commands[..., None]
    first = np.argmax(within, axis=-1)
    rise = np.where(within.any(axis=-1), (first + 1) * dt, np.nan)
    return {"tracking_error": err.mean(-1), "smoothness": diffs.mean(-1),
            "steady_state_error": err[..., -last:].mean(-1), "rise_time": rise,
            "env_return": np.asarray(ep.reward).sum(-1)}


def _nan_summary(values: Any) -> dict[str, float]:
    """Mean and std over the non-NaN values (NaN for both, and no warning, when there are none:
    a rise time no episode reached)."""
    v = np.asarray(values, np.float64).ravel()
    v = v[~np.isnan(v)]
    return {"mean": float(v.mean()) if v.size else float("nan"),
            "std": float(v.std()) if v.size else float("nan")}


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [_jsonable(v) for v in np.asarray(x).tolist()] if isinstance(
            x, np.ndarray) else [_jsonable(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def reference_rows(env: Any, steps: int, ramp: tuple[float, float, int] = RAMP
                   ) -> dict[str, Any]:
    """The expert Controller's per-episode metrics and the full-torque bound on the ramp."""
    cmds = jnp.asarray(ramp_commands(ramp), jnp.float32)
    ep = jax.jit(lambda c: rollout(env, env.expert_action, c, steps))(cmds)
    ctrl = episode_metrics(ep, cmds, env.dt)
    bound = np.asarray(jax.jit(lambda c: full_torque_bound(env, c))(cmds))
    return {"controller": ctrl, "full_torque_bound": bound}


def agent_rows(env: Any, act: Callable[[Any, jax.Array], jax.Array], params: Sequence[Any],
               steps: int, ramp: tuple[float, float, int] = RAMP) -> list[dict[str, np.ndarray]]:
    """Per-agent, per-episode metrics (agents, commands), one dict per stacked tree in `params`;
    `act(p, obs)` -> action. Trees of equal shapes (the shipped and the last actors) share one
    compiled rollout."""
    cmds = jnp.asarray(ramp_commands(ramp), jnp.float32)
    mesh = getattr(getattr(jax.tree.leaves(params[0])[0], "sharding", None), "mesh", None)

    def one(p: Any) -> Episode:
        return rollout(env, lambda o: act(p, o), cmds, steps)

    @jax.jit
    def run(params):
        return agent_map(one, mesh)(params) if mesh else map_agents(one, params, len(cmds))

    rows = []
    for p in params:
        ep = distributed.gather(run(p))  # each process rolls out its own agents
        rows.append(episode_metrics(ep, cmds[None], env.dt) | {"speeds": np.asarray(ep.speed)})
    return rows


def convergence(rewards: np.ndarray, episodes: np.ndarray) -> dict[str, Any]:
    """Convergence episode and stability grade from a per-chunk true-reward curve.

    Final level F = mean of the last 10 % of chunks; band = the larger of 10 % of the curve's
    range and three times its chunk-to-chunk noise (robust sigma from second differences,
    which a piecewise-linear trend leaves at zero: 1.4826 * MAD / sqrt(6)), so that a curve
    flat within its noise, as the randomly drawn commands make it, is not graded unstable.
    The convergence episode is the first logged episode count after which every chunk stays
    within the band of F. Grade: 'stable' if that happens within the first 80 % of the run,
    'late' if after, 'unstable' if even the last 10 % leave the band.
    """
    from scipy.stats import median_abs_deviation

    r = np.asarray(rewards, float)
    n = len(r)
    tail = max(1, n // 10)
    final = r[-tail:].mean()
    noise = median_abs_deviation(np.diff(r, 2), scale="normal") / np.sqrt(6) if n > 2 else 0.0
    band = max(0.1 * (r.max() - r.min()), 3 * noise, 1e-6)
    inside = np.abs(r - final) <= band
    outside = np.nonzero(~inside)[0]
    first = 0 if outside.size == 0 else outside[-1] + 1
    if not inside[-tail:].all() or first >= n:
        return {"episode": None, "grade": "unstable", "final_reward": final, "band": band}
    grade = "stable" if first <= 0.8 * (n - 1) else "late"
    return {"episode": int(episodes[first]), "grade": grade, "final_reward": final, "band": band}


STABILITY_RULE = (
    "per seed, on the per-chunk mean true (unshaped) reward: final level F = mean of the last "
    "10% of chunks, band = the larger of 10% of the curve's range and 3 sigma of its "
    "chunk-to-chunk noise (sigma = 1.4826 MAD of second differences / sqrt 6); convergence "
    "episode = first logged episode after which every chunk stays within F +/- band; 'stable' "
    "if it converges within the first 80% of training, 'late' if after, 'unstable' if the last "
    "10% leave the band. The variant grade is the worst grade of its seeds.")
GRADE_ORDER = ("stable", "late", "unstable")


def evaluate_run(run_dir: str | Path, run: LoadedRun | None = None) -> dict[str, Any]:
    """Evaluate a run directory (its latest checkpoint, else a finished run's saved policies, or
    the in-memory `run` the trainer just finished) and write eval.json there (process 0 of
    several, after gathering every agent)."""
    run = run or load_run(run_dir)
    env = measured_env(run.cfg, run.env)
    trainer, params, specs, history = run.trainer, run.policy_params, run.specs, run.history
    steps, ramp = run.cfg.robot.episode_steps, run_ramp(run.cfg)
    act = lambda p, o: trainer.deterministic_action(p[0], p[1], o)  # noqa: E731
    shipped = [(params, specs)] + ([(run.last_params, specs)] if run.last_params is not None else [])
    rows, *last = agent_rows(env, act, shipped, steps, ramp)
    refs = reference_rows(env, steps, ramp)
    n = len(run.labels)
    out: dict[str, Any] = {"commands": ramp_commands(ramp), "run": run.cfg.name,
                           "iterations": run.iterations,
                           "labels": run.labels, "seeds": [int(s) for s in distributed.gather(specs.seed)]}
    for key in METRICS:
        out[key] = rows[key]
    # The Controller is deterministic: the same values stand for every seed.
    out["controller"] = {k: [v] * n for k, v in refs["controller"].items()}
    out["full_torque_bound"] = refs["full_torque_bound"]
    conv = [convergence(history[i]["reward_true"], history[i]["episodes"])
            for i in range(len(history))]
    out["convergence_episode"] = [c["episode"] for c in conv]
    grades = [c["grade"] for c in conv]
    out["stability"] = {"per_seed": grades,
                        "grade": max(grades, key=GRADE_ORDER.index) if grades else None,
                        "rule": STABILITY_RULE}
    if last:  # averaged policies: their online actors too (LAST_ACTOR)
        out["last_actor"] = {k: last[0][k] for k in LAST_ACTOR}
    out["summary"] = {k: _nan_summary(out[k]) for k in METRICS}
    payload = _jsonable(out)
    if distributed.primary():
        write_json(RunDir(run_dir).eval, payload)
    return payload


def main(argv: list[str] | None = None) -> int:
    ap = ArgumentParser(prog="python -m kamma_jax.evaluate",
                        description="Evaluate a run directory's latest checkpoint (or, where its "
                                    "checkpoints were deleted, its saved final policies) on the "
                                    "SPEC §7 ramp and write RUN_DIR/eval.json.")
    ap.add_argument("run_dir")
    shift = ap.add_mutually_exclusive_group()
    shift.add_argument("--set", action="append", default=[], metavar="GROUP.FIELD=VALUE",
                       help="evaluate under a shift instead (robot.*, task.*, randomization.*, "
                            "ramp=[LOW,HIGH]); writes RUN_DIR/eval_shift_NAME.json")
    shift.add_argument("--suite", choices=["robustness"],
                       help="evaluate every shift of the suite; writes robustness.json and .md")
    args = ap.parse_args(argv)
    if args.set or args.suite:
        return _shifted(args)
    run = load_run(args.run_dir)
    print(f"evaluating {len(run.labels)} agent(s) on the SPEC §7 ramp "
          f"({run.cfg.train.eval_commands} commands from rest)…",
          file=sys.stderr)
    res = evaluate_run(args.run_dir, run)
    s = res["summary"]
    ctrl = np.asarray(res["controller"]["tracking_error"], float)
    print(f"{args.run_dir}: tracking error {s['tracking_error']['mean']:.4f} ± "
          f"{s['tracking_error']['std']:.4f} m/s (controller {ctrl.mean():.4f}, full-torque bound "
          f"{np.mean(res['full_torque_bound']):.4f}); smoothness {s['smoothness']['mean']:.3f}; "
          f"stability {res['stability']['grade']}; wrote eval.json")
    if "last_actor" in res:
        print(f"the last (online) actor behind the averaged policy: tracking error "
              f"{np.mean(res['last_actor']['tracking_error']):.4f} m/s")
    return 0


def _shifted(args: Any) -> int:
    """`--set` / `--suite`: the evaluation under shifted physics (kamma_jax.robustness)."""
    from kamma_jax import robustness  # it imports this module

    settings = tuple(robustness.parse_setting(s) for s in args.set)
    run = load_run(args.run_dir)
    if args.suite:
        rows = robustness.run_suite(run, args.run_dir, args.suite)
        print(robustness.table(rows) + f"wrote {args.suite}.json, {args.suite}.md and "
              f"{len(rows)} eval_shift_*.json to {args.run_dir}")
        return 0
    res = robustness.evaluate_shift(run, args.run_dir,
                                    robustness.Shift(robustness.shift_name(settings), settings))
    print(robustness.table([res]) + f"wrote eval_shift_{res['shift']}.json")
    return 0


if __name__ == "__main__":
    finish(run_command(main))
