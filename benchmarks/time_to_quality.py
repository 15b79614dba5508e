"""Time to quality: our trainer against Brax SAC and Brax PPO on `skid_steer`, each with the
settings its own ecosystem recommends, scored by the same SPEC §7 ramp evaluation against
training wall-clock time.

    python -m benchmarks.time_to_quality --smoke --budget-s 3 --eval-every-s 1 --seeds 20   # CPU
    python -m benchmarks.time_to_quality --trainers ours --budget-s 90 --json A.json        # GPU
    python -m benchmarks.time_to_quality --merge A.json B.json C.json --json all.json --png all.png

Trainers (one agent per program, one program per seed, run one after another; `--pack-ours`
trains our seeds as the agents of one program instead, how the project trains seeds, each seed's
clock then the pack's, no faster than one agent alone; the JSON is rewritten after each seed):

- `ours`: the project default, i.e. the README command's variant (`train.py --algo kamma
  --curriculum gv --num-envs 256`: KAMMA 4D, GV curriculum, the robust core of
  docs/learning.md); `--config` / `--set` change it. Trained past its configured episodes if
  the budget allows (the expert schedule then stays at 0). Scored is the policy it ships, the
  moving average of its actor; where it averages, the online actor's curve is scored too, as
  `ours-last` (`--ours-label` + "-last"): the average's lag, off the shipped curve.
- `sac`: `brax.training.agents.sac.train` with MuJoCo Playground's DM Control SAC block
  (`mujoco_playground/config/dm_control_suite_params.py`, `brax_sac_config`, the only SAC
  recipe in Playground): observation normalisation, discount 0.99, reward scaling 1.0,
  learning rate 1e-3, 128 envs, batch 512, 8 gradient updates per env step, replay 4 Mi with
  8,192 prefill, LayerNorm Q network, brax's default 256-256 ReLU networks. Playground's
  `num_resets_per_eval` is not an argument of brax 0.14.2's SAC and is dropped.
- `ppo`: `brax.training.agents.ppo.train` with Playground's locomotion PPO block
  (`mujoco_playground/config/locomotion_params.py`, `brax_ppo_config` default: the joystick
  velocity-tracking tasks, the closest to ours): observation normalisation, discount 0.97,
  reward scaling 1.0, learning rate 3e-4, entropy 1e-2, 8,192 envs, batch 256 x 32
  minibatches, unroll 20, 4 updates per batch, max grad norm 1.0, policy 128x4 and value
  256x5 swish networks. `num_resets_per_eval` is 0 here (Playground: 10): our epochs are a
  single PPO update (a few seconds), and resetting every env that often would cut the
  100-step episodes short.

Common to all: the env is `packs.make_env(config)` (the brax interface with action_dim 4), the
episode length is the robot's (100 control steps), `--envs` replaces every trainer's env count;
the ramp is driven on `packs.measured_env` (the nominal robot where the config randomises, as
every ramp of the project); `--score-set` changes the scoring robot alone (a cheaper robot in
training, e.g. half the physics rate, scored on the default one).

Evaluation: every `--eval-every-s` seconds of training clock the current policy parameters are
copied to the host (a snapshot, plus one at 0 s and one at the end); after each training run
all its snapshots are scored in one vmapped call by `kamma_jax.evaluate`'s `rollout` and
`episode_metrics` (50 commands linspace(1, 2), from rest, deterministic, no expert; tracking
error = mean |v_cmd - v|), the Controller by the same code. Action convention: the env takes
brax actions a in [-1, 1] (torque = T_min + (a + 1)/2 (T_max - T_min)); brax's deterministic
policy is tanh of the Gaussian mean, already in [-1, 1], so it drives the env unchanged; ours is
`Trainer.deterministic_action` (2u - 1 of the sigmoid actor's u in [0, 1]).

Training clock, for every trainer alike: the wall time of training calls only, without
evaluation (ours: the compiled chunk calls; brax: its own `training/walltime`, which times
prefill and epochs and leaves out its evaluator) and without compilation (ours is compiled
ahead of time; for brax the trace/lower/compile spans that JAX reports inside the clock are
subtracted, `benchmarks.common.CompileSpans`). Compile time is reported apart. Brax's own
evaluator is replaced by a recorder of the parameters (SAC, which has no `policy_params_fn` in
0.14.2: google/brax#487) or switched off (`run_evals=False`, PPO, whose parameters come from
`policy_params_fn`), since we evaluate with our code and it is outside the clock anyway.

Metrics per run (curve = training seconds t_i, tracking error e_i, t_0 = 0):
time to the Controller = the first crossing of the Controller's tracking error by the
piecewise-linear curve (linear interpolation between the last evaluation above and the first at
or below), "not reached in T s" if no evaluation is at or below it; stays from = the same crossing
after the last evaluation above, i.e. the time from which the curve stays at or below the
Controller to the run's end ("above at the end" if the last evaluation is above; a first
crossing that does not hold shows as the gap between the two); best = min_i e_i; AUC = mean
tracking error over the common window [0, W] of the piecewise-linear curve, W = the shortest
run's last evaluation time over all trainers and seeds. Per trainer: medians over seeds (a seed
that never reaches, or is above at the end, counts as infinitely late).
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from unittest import mock

import jax
import jax.numpy as jnp
import numpy as np
import yaml

from benchmarks import brax_baselines  # noqa: F401  (installs the device_put_replicated shim)
from benchmarks.common import SMOKE_CONFIG, CompileSpans, device_info, print_table, write_json
from kamma_jax import config as C
from kamma_jax.envs import full_torque_bound
from kamma_jax.evaluate import RAMP, episode_metrics, map_agents, ramp_commands, rollout
from kamma_jax.packs import build_pack, make_env, measured_env, nominal_env, single
from kamma_jax.trainer import AgentSpec, stack_specs

TRAINERS = ("ours", "sac", "ppo")
SAC = {"normalize_observations": True, "discounting": 0.99, "reward_scaling": 1.0,
       "learning_rate": 1e-3, "num_envs": 128, "batch_size": 512, "grad_updates_per_step": 8,
       "max_replay_size": 1048576 * 4, "min_replay_size": 8192, "action_repeat": 1,
       "network.q_network_layer_norm": True}
"""Playground dm_control_suite_params.brax_sac_config (unchanged but num_timesteps/num_evals)."""
PPO = {"normalize_observations": True, "discounting": 0.97, "reward_scaling": 1.0,
       "learning_rate": 3e-4, "entropy_cost": 1e-2, "num_envs": 8192, "batch_size": 256,
       "num_minibatches": 32, "unroll_length": 20, "num_updates_per_batch": 4,
       "max_grad_norm": 1.0, "action_repeat": 1, "num_resets_per_eval": 0,
       "network.policy_hidden_layer_sizes": (128,) * 4,
       "network.value_hidden_layer_sizes": (256,) * 5}
"""Playground locomotion_params.brax_ppo_config default block (num_resets_per_eval: see above)."""
OURS_CHUNK = 10
"""Iterations per compiled call of ours: the clock's resolution (~0.6 s on an H100/H200)."""
SAC_EPOCH = 10
"""Actor steps (each: every env steps once, then grad_updates_per_step updates) per SAC epoch."""
MAX_EPOCHS = 100_000
"""Brax's num_evals: more epochs than any budget uses; training stops on the budget."""

SMOKE_SAC = {"batch_size": 32, "min_replay_size": 64, "max_replay_size": 10_000,
             "grad_updates_per_step": 1, "network.hidden_layer_sizes": (16, 16)}
SMOKE_PPO = {"num_minibatches": 2, "unroll_length": 5, "num_updates_per_batch": 1,
             "network.policy_hidden_layer_sizes": (16, 16),
             "network.value_hidden_layer_sizes": (16, 16)}
SMOKE_RAMP = (1.0, 2.0, 5)
SMOKE_ENVS = 4
"""--smoke: with SMOKE_CONFIG (ours) and SMOKE_SAC / SMOKE_PPO: tiny networks and batches, 20-step
episodes, a 5-command ramp and SMOKE_ENVS envs for every trainer unless --envs says otherwise (a
CPU check; learns nothing; PPO's own 8,192 envs in one vmap would stall a CPU, RESULTS.md §11)."""


# ---------------------------------------------------------------- metrics (pure numpy)

def time_to_threshold(times: np.ndarray, errors: np.ndarray, threshold: float) -> float | None:
    """First time the piecewise-linear curve (times, errors) reaches `threshold` or below;
    None if no evaluation is at or below it."""
    t, e = np.asarray(times, float), np.asarray(errors, float)
    hit = np.nonzero(e <= threshold)[0]
    if hit.size == 0:
        return None
    i = int(hit[0])
    if i == 0:
        return float(t[0])
    frac = (e[i - 1] - threshold) / (e[i - 1] - e[i])
    return float(t[i - 1] + frac * (t[i] - t[i - 1]))


def time_to_stay(times: np.ndarray, errors: np.ndarray, threshold: float) -> float | None:
    """Time from which the piecewise-linear curve stays at `threshold` or below to the run's end
    (its crossing after the last evaluation above); None if the last evaluation is above."""
    t, e = np.asarray(times, float), np.asarray(errors, float)
    if e[-1] > threshold:
        return None
    above = np.nonzero(e > threshold)[0]
    return float(t[0]) if above.size == 0 else time_to_threshold(t[above[-1]:], e[above[-1]:],
                                                                 threshold)


def mean_over_window(times: np.ndarray, errors: np.ndarray, window: float) -> float:
    """Mean of the piecewise-linear curve over [times[0], window] (trapezoids; window <= last)."""
    t, e = np.asarray(times, float), np.asarray(errors, float)
    if window <= t[0]:
        return float(e[0])
    inside = t < window
    tt = np.append(t[inside], window)
    ee = np.append(e[inside], np.interp(window, t, e))
    return float(np.sum(np.diff(tt) * (ee[1:] + ee[:-1]) / 2) / (window - t[0]))


def run_metrics(times: list[float], errors: list[float], env_steps: list[int], threshold: float,
                window: float) -> dict[str, Any]:
    """Time to the threshold (first and to stay), the env steps collected by the first crossing
    (interpolated on its segment like the time: how much data, apart from how fast it came),
    best error and AUC of one run (module docstring)."""
    first = time_to_threshold(times, errors, threshold)
    return {"time_to_controller_s": first,
            "env_steps_to_controller": None if first is None else float(
                np.interp(first, times, env_steps)),
            "time_to_stay_s": time_to_stay(times, errors, threshold),
            "best_tracking_error": float(np.min(errors)),
            "auc": mean_over_window(times, errors, window)}


def median_time(times: list[float | None]) -> float | None:
    """Median over seeds with never-reached (None) as +inf; None if that median is infinite."""
    m = float(np.median([math.inf if t is None else t for t in times]))
    return m if math.isfinite(m) else None


def summarize(payload: dict[str, Any]) -> dict[str, Any]:
    """Add per-run metrics and per-trainer medians to `payload` (its runs and the Controller's
    tracking error), over the common window of all runs."""
    runs = [r for t in payload["trainers"].values() for r in t["runs"]]
    window = min(r["times_s"][-1] for r in runs)
    payload["common_window_s"] = window
    threshold = payload["controller_tracking_error"]
    for t in payload["trainers"].values():
        for r in t["runs"]:
            r.update(run_metrics(r["times_s"], r["tracking_error"], r["env_steps"], threshold,
                                 window))
        rs = t["runs"]
        t["summary"] = {
            "seeds": len(rs),
            "reached": sum(r["time_to_controller_s"] is not None for r in rs),
            "time_to_controller_s": median_time([r["time_to_controller_s"] for r in rs]),
            "env_steps_to_controller": median_time([r["env_steps_to_controller"] for r in rs]),
            "stayed": sum(r["time_to_stay_s"] is not None for r in rs),
            "time_to_stay_s": median_time([r["time_to_stay_s"] for r in rs]),
            "best_tracking_error": float(np.median([r["best_tracking_error"] for r in rs])),
            "auc": float(np.median([r["auc"] for r in rs])),
            "compile_s": float(np.median([r["compile_s"] for r in rs])),
            "trained_s": float(np.median([r["times_s"][-1] for r in rs])),
        }
    return payload


# ---------------------------------------------------------------- snapshots and evaluation

@dataclass
class Run:
    """One trainer's run of one seed: snapshot times (training clock), env steps, parameters."""

    seed: int
    every_s: float
    budget_s: float
    times_s: list[float] = field(default_factory=list)
    env_steps: list[int] = field(default_factory=list)
    params: list[Any] = field(default_factory=list)
    compile_s: float = 0.0
    next_s: float = 0.0

    def offer(self, clock_s: float, env_steps: int, params: Callable[[], Any]) -> bool:
        """Keep a host copy of the parameters (`params()`, read only when a snapshot is due) at
        0 s, whenever the clock has passed the next multiple of `every_s`, and at the end; True
        once the budget is spent (stop now)."""
        done = clock_s >= self.budget_s
        if clock_s >= self.next_s or done:
            self.times_s.append(float(clock_s))
            self.env_steps.append(int(env_steps))
            self.params.append(jax.device_get(params()))
            self.next_s = (math.floor(clock_s / self.every_s) + 1) * self.every_s
        return done

    def row(self, errors: np.ndarray) -> dict[str, Any]:
        return {"seed": self.seed, "compile_s": self.compile_s, "times_s": self.times_s,
                "env_steps": self.env_steps, "tracking_error": [float(e) for e in errors]}


def ramp_errors(env: Any, act: Callable[[Any, jax.Array], jax.Array],
                ramp: tuple[float, float, int]) -> Callable[[Any], np.ndarray]:
    """A jitted scorer: stacked parameters (n, ...) -> each one's mean tracking error over the
    ramp, by kamma_jax.evaluate's rollout and episode_metrics; `act(params, obs)` -> action."""
    cmds = jnp.asarray(ramp_commands(ramp), jnp.float32)
    steps = env.robot.episode_steps

    @jax.jit
    def run(params):  # on the CPU in blocks of snapshots (evaluate.map_agents: the LAPACK hang)
        return map_agents(lambda p: rollout(env, lambda o: act(p, o), cmds, steps), params,
                          len(cmds))

    def score(params: Any) -> np.ndarray:
        ep = run(params)
        m = episode_metrics(ep, cmds[None], env.dt)
        return m["tracking_error"].mean(-1)

    return score


def evaluate_run(run: Run, score: Callable[[Any], np.ndarray], slots: int) -> np.ndarray:
    """Score all snapshots of `run` in one call, padded to `slots` (one compile per trainer)."""
    snaps = run.params + [run.params[-1]] * (slots - len(run.params))
    stacked = jax.tree.map(lambda *xs: np.stack(xs), *snaps)
    return score(stacked)[:len(run.params)]


# ---------------------------------------------------------------- the trainers

LAST = "-last"
"""Suffix of our online actor's curve beside the shipped (averaged) one's."""


def train_ours(cfg: C.ExperimentConfig, score_env: Any, seeds: list[int],
               new_run: Callable[[int], Run], score_slots: int, ramp: tuple[float, float, int],
               packed: bool,
               emit: Callable[[str, list[dict[str, Any]]], None]) -> None:
    """Our trainer: one agent per seed, the chunk program compiled once and reused; or, packed,
    all seeds as agents of one program (each seed's clock is then the pack's). Scored: the
    shipped policy, and where that is an average of the actor also the online actor (suffix
    LAST: how much of the time to quality is the average's lag), on `score_env`. `emit(suffix,
    rows)` gets the rows so far after each seed."""
    pack = build_pack(single(cfg))
    trainer = pack.trainer
    spec0 = jax.tree.map(lambda x: x[0], pack.specs)

    def act(params: Any, obs: jax.Array) -> jax.Array:  # params of a pack of one agent
        return trainer.deterministic_action(jax.tree.map(lambda x: x[0], params), spec0, obs)

    actors: dict[str, Callable[[Any], Any]] = {"": lambda st: st.agent.shipped_params}
    if cfg.agent.policy_average_steps > 0:
        actors[LAST] = lambda st: st.agent.policy_params
    score = ramp_errors(score_env, act, ramp)
    compiled, compile_s, rows = None, 0.0, {k: [] for k in actors}
    for group in [list(seeds)] if packed else [[s] for s in seeds]:
        runs = {k: [new_run(seed) for seed in group] for k in actors}
        specs = stack_specs([AgentSpec.from_config(cfg, seed) for seed in group])
        state = jax.block_until_ready(trainer.init(specs))  # not on the clock
        if compiled is None:
            t0 = time.perf_counter()
            compiled = trainer.run_chunk.lower(state, specs, OURS_CHUNK).compile()
            compile_s = time.perf_counter() - t0
        clock, steps = 0.0, np.zeros(len(group), np.int64)
        while True:
            params = {k: get(state) for k, get in actors.items()}
            done = [run.offer(clock, int(steps[i]),
                              lambda i=i, p=params[k]: jax.tree.map(lambda x: x[i:i + 1], p))
                    for k in actors for i, run in enumerate(runs[k])]
            if all(done):
                break
            t0 = time.perf_counter()
            state, summary = compiled(state, specs)
            steps = np.asarray(jax.device_get(summary["env_steps"]))
            clock += time.perf_counter() - t0
        for k in actors:
            for run in runs[k]:
                run.compile_s = compile_s
                rows[k].append(run.row(evaluate_run(run, score, score_slots)))
                print(f"ours{k} seed {run.seed}: {len(run.times_s)} evaluations, "
                      f"{run.env_steps[-1]:,} env steps in {clock:.1f} s ({len(group)} agent(s) "
                      f"in the program), tracking error {rows[k][-1]['tracking_error'][-1]:.4f}",
                      flush=True)
            emit(k, rows[k])


class _Budget(Exception):
    """Raised from a brax callback when the training clock has spent the budget."""


class _BraxClock:
    """Brax callbacks: hold the latest parameters, read brax's training clock, take snapshots."""

    def __init__(self, run: Run, spans: CompileSpans):
        self.run, self.spans = run, spans
        self.pending: Any = None
        self.make_policy: Callable[..., Any] | None = None
        self.start: float | None = None

    def params_fn(self, step: int, make_policy: Callable[..., Any], params: Any) -> None:
        """PPO's policy_params_fn: (normaliser, policy, value) -> keep the first two."""
        self.make_policy, self.pending = make_policy, (params[0], params[1])
        if step == 0:  # no progress_fn call at step 0 without brax's own evaluation
            self.progress(0, {})

    def progress(self, step: int, metrics: dict[str, Any]) -> None:
        now = time.time()
        if self.start is None:
            self.start = now  # everything after this is prefill or training epochs
        compile_s = self.spans.seconds(self.start, now)
        self.run.compile_s = compile_s
        clock = float(metrics.get("training/walltime", 0.0)) - compile_s
        if self.run.offer(max(clock, 0.0), step, lambda: self.pending):
            raise _Budget


def _recording_evaluator(clock: _BraxClock) -> type:
    """Stands in for `brax.training.acting.Evaluator` in SAC: records the parameters it is
    given (SAC's eval points) and runs no rollout of its own."""

    class Recorder:
        def __init__(self, _env: Any, eval_policy_fn: functools.partial, **_: Any):
            clock.make_policy = eval_policy_fn.func

        def run_evaluation(self, params: Any, training_metrics: dict[str, Any],
                           aggregate_episodes: bool = True) -> dict[str, Any]:
            clock.pending = params
            return dict(training_metrics)

    return Recorder


def _deterministic(make_policy: Callable[..., Any]) -> Callable[[Any, jax.Array], jax.Array]:
    """Brax's deterministic policy (tanh of the mean, in [-1, 1]) as `act(params, obs)`."""
    key = jax.random.PRNGKey(0)  # unused by a deterministic policy
    return lambda params, obs: make_policy(params, deterministic=True)(obs, key)[0]


def brax_kwargs(settings: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """(train kwargs, network kwargs) from a settings dict whose network fields start 'network.'."""
    net = {k.split(".", 1)[1]: v for k, v in settings.items() if k.startswith("network.")}
    return {k: v for k, v in settings.items() if not k.startswith("network.")}, net


def train_brax(algo: str, env: Any, score_env: Any, settings: dict[str, Any], seeds: list[int],
               new_run: Callable[[int], Run], score_slots: int, ramp: tuple[float, float, int],
               emit: Callable[[list[dict[str, Any]]], None]) -> None:
    """Brax SAC or PPO, one train call per seed, stopped when the training clock passes the
    budget; parameters are snapshotted at brax's epoch ends and scored on `score_env` (the
    nominal robot where `env` randomises). `emit(rows)`: the rows so far, after each seed."""
    from brax.training import acting
    from brax.training.agents.ppo import networks as ppo_networks
    from brax.training.agents.ppo import train as ppo
    from brax.training.agents.sac import networks as sac_networks
    from brax.training.agents.sac import train as sac

    kw, net = brax_kwargs(settings)
    episode = env.robot.episode_steps
    n = kw["num_envs"]
    rows, score = [], None
    spans = CompileSpans()
    try:
        for seed in seeds:
            run = new_run(seed)
            clock = _BraxClock(run, spans)
            common = dict(environment=env, episode_length=episode, seed=seed,
                          num_evals=MAX_EPOCHS, progress_fn=clock.progress, **kw)
            try:
                if algo == "sac":
                    prefill = -(-kw["min_replay_size"] // n) * n
                    steps = prefill + (MAX_EPOCHS - 1) * SAC_EPOCH * n
                    factory = functools.partial(sac_networks.make_sac_networks, **net)
                    with mock.patch.object(acting, "Evaluator", _recording_evaluator(clock)):
                        sac.train(num_timesteps=steps, network_factory=factory, **common)
                else:
                    per_update = kw["batch_size"] * kw["num_minibatches"] * kw["unroll_length"]
                    factory = functools.partial(ppo_networks.make_ppo_networks, **net)
                    ppo.train(num_timesteps=(MAX_EPOCHS - 1) * per_update, run_evals=False,
                              network_factory=factory, policy_params_fn=clock.params_fn,
                              **common)
                raise RuntimeError(f"brax {algo} ended before the budget; raise MAX_EPOCHS")
            except _Budget:
                pass
            if score is None:  # the same networks for every seed: one scorer, one compile
                score = ramp_errors(score_env, _deterministic(clock.make_policy), ramp)
            rows.append(run.row(evaluate_run(run, score, score_slots)))
            print(f"brax {algo} seed {seed}: {len(run.times_s)} evaluations, "
                  f"{run.env_steps[-1]:,} env steps in {run.times_s[-1]:.1f} s (+{run.compile_s:.1f} s "
                  f"compile), tracking error {rows[-1]['tracking_error'][-1]:.4f}", flush=True)
            emit(rows)
    finally:
        spans.close()


# ---------------------------------------------------------------- output

def controller_reference(env: Any, ramp: tuple[float, float, int]) -> dict[str, float]:
    """The Controller's mean tracking error on the ramp (same code) and the full-torque bound."""
    score = ramp_errors(env, lambda _p, o: env.expert_action(o), ramp)
    cmds = jnp.asarray(ramp_commands(ramp), jnp.float32)
    bound = np.asarray(jax.jit(lambda c: full_torque_bound(env, c))(cmds))
    return {"controller_tracking_error": float(score(np.zeros((1,)))[0]),
            "full_torque_bound": float(bound.mean())}


def table(payload: dict[str, Any]) -> None:
    """Print one row per trainer (medians over seeds) and one per run."""
    def reached(t: float | None, s: dict[str, Any]) -> str:
        return f"{t:.1f}" if t is not None else f"not reached in {s['trained_s']:.0f} s"

    def steps(n: float | None) -> str:
        return "—" if n is None else f"{n:,.0f}"

    def stays(t: float | None, stayed: int, seeds: int) -> str:
        return (f"{t:.1f}" if t is not None else "above at the end") + (
            f" ({stayed}/{seeds})" if seeds > 1 else "")

    rows = []
    for name, t in payload["trainers"].items():
        s = t["summary"]
        rows.append({"trainer": name, "seeds": f"{s['reached']}/{s['seeds']} reached",
                     "time to Controller s": reached(s["time_to_controller_s"], s),
                     "env steps to it": steps(s["env_steps_to_controller"]),
                     "stays from s": stays(s["time_to_stay_s"], s["stayed"], s["seeds"]),
                     "best TE m/s": s["best_tracking_error"], "AUC m/s": s["auc"],
                     "compile s": s["compile_s"], "trained s": s["trained_s"]})
    cols = list(rows[0])
    print(f"\nmedians over seeds; Controller {payload['controller_tracking_error']:.4f} m/s, "
          f"full-torque bound {payload['full_torque_bound']:.4f} m/s; AUC = mean tracking error "
          f"over the first {payload['common_window_s']:.1f} s of training")
    print_table(rows, cols)
    per_run = [{"trainer": name, "seed": r["seed"], "time to Controller s":
                reached(r["time_to_controller_s"], {"trained_s": r["times_s"][-1]}),
                "env steps to it": steps(r["env_steps_to_controller"]),
                "stays from s": stays(r["time_to_stay_s"], 1, 1),
                "best TE m/s": r["best_tracking_error"], "AUC m/s": r["auc"],
                "compile s": r["compile_s"], "trained s": r["times_s"][-1],
                "env steps": r["env_steps"][-1]}
               for name, t in payload["trainers"].items() for r in t["runs"]]
    print()
    print_table(per_run, list(per_run[0]))


def plotted(payload: dict[str, Any], names: list[str] | None) -> list[str]:
    """The trainers a figure draws: `names` in their order (every trainer when None); an unknown
    name is refused, naming the trainers there are."""
    have = list(payload["trainers"])
    if names is None:
        return have
    unknown = [n for n in names if n not in have]
    if unknown:
        raise SystemExit(f"--plot {' '.join(unknown)}: no such trainer here; there are "
                         f"{', '.join(have)}")
    return list(names)


def figure(payload: dict[str, Any], path: str, names: list[str] | None = None) -> None:
    """Tracking error against training seconds: per-seed curves thin, the median thick; `names`
    picks the trainers drawn (`plotted`)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = plotted(payload, names)
    colors = plt.get_cmap("tab10" if len(names) <= 10 else "tab20").colors
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for i, name in enumerate(names):
        t, color = payload["trainers"][name], colors[i % len(colors)]
        for r in t["runs"]:
            ax.plot(r["times_s"], r["tracking_error"], color=color, alpha=0.3, lw=0.8)
        end = min(r["times_s"][-1] for r in t["runs"])
        grid = np.linspace(0.0, end, 200)
        med = np.median([np.interp(grid, r["times_s"], r["tracking_error"]) for r in t["runs"]],
                        axis=0)
        ax.plot(grid, med, color=color, lw=2.2, label=f"{name} (median of {len(t['runs'])})")
    ax.axhline(payload["controller_tracking_error"], color="k", ls="--", lw=1.2,
               label="Controller")
    ax.axhline(payload["full_torque_bound"], color="0.5", ls=":", lw=1.2,
               label="full-torque bound")
    ax.set_xlabel("training wall-clock s (evaluation and compilation excluded)")
    ax.set_ylabel("ramp tracking error m/s (SPEC §7)")
    ax.set_title(f"time to quality, {payload['info']['device']}")
    ax.legend(fontsize=8)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def merge(paths: list[str]) -> dict[str, Any]:
    """Join the trainers of several JSON outputs (same Controller, i.e. same ramp and robot)."""
    parts = [json.loads(Path(p).read_text()) for p in paths]
    out = {k: v for k, v in parts[0].items() if k != "trainers"} | {"trainers": {}}
    sources: dict[str, str] = {}  # trainer -> the file it first came from
    for p, part in zip(paths, parts, strict=True):
        if not math.isclose(part["controller_tracking_error"], out["controller_tracking_error"],
                            rel_tol=1e-6):
            raise SystemExit(f"{p}: another Controller tracking error (another ramp or robot)")
        for name, t in part["trainers"].items():
            kept = out["trainers"].setdefault(name, {**t, "runs": []})
            first = sources.setdefault(name, p)
            if kept["settings"] != t["settings"]:
                raise SystemExit(f"{p}: trainer {name!r} has other settings than in {first}; "
                                 "give one of them another --ours-label")
            kept["runs"] += t["runs"]
    out["merged_from"] = paths
    return out


def parse_sets(items: list[str]) -> dict[str, Any]:
    """KEY=VALUE (YAML values) into a dict."""
    out = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep:
            raise SystemExit(f"expected KEY=VALUE, got {item!r}")
        out[key] = yaml.safe_load(raw)
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trainers", nargs="+", choices=TRAINERS, default=list(TRAINERS))
    ap.add_argument("--seeds", type=int, nargs="+", default=[20, 21, 22])
    ap.add_argument("--budget-s", type=float, default=90.0,
                    help="training clock per trainer per seed")
    ap.add_argument("--eval-every-s", type=float, default=5.0)
    ap.add_argument("--pack-ours", action="store_true",
                    help="train our seeds as agents of one program (each seed timed on the pack's clock)")
    ap.add_argument("--envs", type=int,
                    help=f"env count of every trainer (default: each its own; with --smoke {SMOKE_ENVS})")
    ap.add_argument("--config", help="our YAML config (default: the project default, GV)")
    ap.add_argument("--ours-label", default="ours",
                    help="our trainer's name in the JSON and figure (to merge several of our configs)")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                    help="override a field of our config")
    ap.add_argument("--score-set", action="append", default=[], metavar="FIELD=VALUE",
                    help="override a field of our config for the scoring robot only (the ramp of "
                         "every trainer and the Controller's), e.g. train at robot.physics_hz=300 "
                         "and score at 600")
    ap.add_argument("--sac", action="append", default=[], metavar="KEY=VALUE",
                    help="override a sac.train argument or network.FIELD")
    ap.add_argument("--ppo", action="append", default=[], metavar="KEY=VALUE",
                    help="override a ppo.train argument or network.FIELD")
    ap.add_argument("--smoke", action="store_true",
                    help="tiny networks, batches, episodes, ramp and env counts for a CPU check")
    ap.add_argument("--merge", nargs="+", metavar="JSON", help="combine earlier outputs instead")
    ap.add_argument("--json")
    ap.add_argument("--png")
    ap.add_argument("--plot", nargs="+", metavar="TRAINER",
                    help="the trainers the PNG draws, in this order (default: every one)")
    args = ap.parse_args(argv)
    if not args.ours_label or args.ours_label in TRAINERS[1:]:
        ap.error(f"--ours-label must be a non-empty name other than {', '.join(TRAINERS[1:])}, "
                 f"got {args.ours_label!r}")

    if args.merge:
        payload = summarize(merge(args.merge))
    else:
        payload = measure(args)
    table(payload)
    write_json(args.json, payload)
    if args.png:
        figure(payload, args.png, args.plot)


def scoring_env(cfg: C.ExperimentConfig, env: Any, score_sets: list[str]) -> Any:
    """The robot every ramp is driven on: `measured_env` of the trainer's config, or of that
    config with `score_sets` applied, which must keep the trainer's observation and action sizes,
    control rate and episode length (a policy trained on one robot, scored on another)."""
    if not score_sets:
        return measured_env(cfg, env)
    score = nominal_env(C.override(cfg, score_sets))  # measured_env's robot, built once
    for name in ("observation_size", "action_size"):
        if getattr(score, name) != getattr(env, name):
            raise SystemExit(f"--score-set {' '.join(score_sets)}: the scoring robot's {name} is "
                             f"{getattr(score, name)}, the trainer's {getattr(env, name)}; "
                             "only settings that keep the policy's inputs and outputs are allowed")
    for name, what in (("control_hz", "control rate is {} Hz"),
                       ("episode_steps", "episode has {} control steps")):
        mine, theirs = getattr(score.robot, name), getattr(env.robot, name)
        if mine != theirs:
            raise SystemExit(f"--score-set {' '.join(score_sets)}: the scoring {what.format(mine)}, "
                             f"the trainer's {theirs}; keep the control rate and episode length")
    return score


def measure(args: argparse.Namespace) -> dict[str, Any]:
    """Train every requested trainer for every seed and score the snapshots."""
    base = C.load(args.config) if args.config else C.override(C.ExperimentConfig(),
                                                               ["curriculum.kind=gv"])
    envs = args.envs or (SMOKE_ENVS if args.smoke else None)
    sets = (SMOKE_CONFIG if args.smoke else []) + (
        [f"train.num_envs={envs}"] if envs else []) + args.set
    cfg = C.override(base, sets)
    ramp = SMOKE_RAMP if args.smoke else RAMP
    env = make_env(cfg)
    score_env = scoring_env(cfg, env, args.score_set)  # every trainer's ramp and the Controller's
    sac_set = SAC | (SMOKE_SAC if args.smoke else {}) | parse_sets(args.sac)
    ppo_set = PPO | (SMOKE_PPO if args.smoke else {}) | parse_sets(args.ppo)
    if envs:
        sac_set["num_envs"] = ppo_set["num_envs"] = envs
    if args.smoke:
        ppo_set["batch_size"] = ppo_set["num_envs"]
    slots = int(args.budget_s // args.eval_every_s) + 2

    def new_run(seed: int) -> Run:
        return Run(seed, args.eval_every_s, args.budget_s)

    payload: dict[str, Any] = {"info": device_info(), "args": vars(args),
                               "ramp": list(ramp), "episode_steps": env.robot.episode_steps,
                               **controller_reference(score_env, ramp), "trainers": {}}

    def summarized() -> dict[str, Any]:  # a JSON-clean copy with the metrics
        return summarize(json.loads(json.dumps(payload, default=list)))

    def emitter(name: str, settings: dict[str, Any]) -> Callable[[str, list[dict[str, Any]]], None]:
        def emit(suffix: str, rows: list[dict[str, Any]]) -> None:  # a cut-off run keeps its seeds
            payload["trainers"][name + suffix] = {"settings": settings, "runs": rows}
            write_json(args.json, summarized())
        return emit

    for name in args.trainers:
        if name == "ours":
            settings: dict[str, Any] = C.to_dict(cfg)
            train_ours(cfg, score_env, args.seeds, new_run, slots, ramp, args.pack_ours,
                       emitter(args.ours_label, settings))
        else:
            settings = sac_set if name == "sac" else ppo_set
            train_brax(name, env, score_env, settings, args.seeds, new_run, slots, ramp,
                       functools.partial(emitter(name, settings), ""))
    return summarized()


if __name__ == "__main__":
    main()
