"""Run a pack of agents (one or more variants x seeds) in one compiled program, end to end:
validate, compile, train chunk by chunk with progress, log, checkpoint, survive signals, stop on
divergence, save the policy and summary, and evaluate."""

from __future__ import annotations

import dataclasses
import json
import shutil
import signal
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax
import numpy as np
import yaml
from jax.sharding import Mesh, NamedSharding, PartitionSpec
from tqdm import tqdm

from envs import SkidSteerEnv
from kamma_jax import checkpointing
from kamma_jax import config as C
from kamma_jax.run_logging import MetricsLog, history
from kamma_jax.trainer import AgentSpec, Trainer, TrainState, stack_specs

STATIC_AGENT_FIELDS = ("hidden", "actor_lr", "critic_lr", "batch_size", "updates_per_step",
                       "learning_starts", "critic_heads")


class RunError(RuntimeError):
    """A run cannot start or continue; the message says why and what to do."""


class DivergenceError(RunError):
    """Training produced non-finite numbers; the last good checkpoint is kept."""


@dataclass(frozen=True)
class Variant:
    """One named configuration trained with several seeds."""

    name: str
    cfg: C.ExperimentConfig
    seeds: tuple[int, ...]


def single(cfg: C.ExperimentConfig) -> list[Variant]:
    """The pack of `train.py`: one variant, `num_seeds` consecutive seeds."""
    seeds = tuple(cfg.train.seed + i for i in range(cfg.train.num_seeds))
    return [Variant(cfg.name, cfg, seeds)]


def shape_key(cfg: C.ExperimentConfig) -> tuple:
    """Everything that fixes array shapes or compiled constants; packs must agree on it."""
    return (cfg.robot, dataclasses.replace(cfg.task, action_dim=4), cfg.randomization,
            tuple(getattr(cfg.agent, f) for f in STATIC_AGENT_FIELDS), cfg.train.num_envs,
            cfg.total_iterations, cfg.chunk_iterations)


def make_env(cfg: C.ExperimentConfig) -> SkidSteerEnv:
    """The four-wheel env the trainer drives (learner action spaces are embedded in it)."""
    return SkidSteerEnv(cfg.robot, dataclasses.replace(cfg.task, action_dim=4), cfg.randomization)


@dataclass
class Pack:
    """Variants, their agents, and the compiled trainer they share."""

    variants: list[Variant]
    env: SkidSteerEnv
    trainer: Trainer
    specs: AgentSpec
    labels: list[str]

    @property
    def cfg(self) -> C.ExperimentConfig:
        return self.variants[0].cfg


def build_pack(variants: list[Variant]) -> Pack:
    """Check the variants can share one program and build it (nothing compiles yet)."""
    if not variants:
        raise RunError("no variants to train")
    base = variants[0].cfg
    for v in variants[1:]:
        if shape_key(v.cfg) != shape_key(base):
            diff = [f for f in C.differing_fields(base, v.cfg)
                    if f.split(".")[0] in ("robot", "train", "randomization") or f.split(".")[-1] in
                    (*STATIC_AGENT_FIELDS, "critics", "core")]
            raise RunError(f"variant {v.name!r} cannot share a program with {variants[0].name!r}:"
                           f" {', '.join(diff)} differ")
    allocated = max(v.cfg.agent.replay_capacity for v in variants)
    env = make_env(base)
    trainer = Trainer(env, base, allocated)
    specs, labels = [], []
    for v in variants:
        for s in v.seeds:
            specs.append(AgentSpec.from_config(v.cfg, s))
            labels.append(f"{v.name}/seed{s}")
    return Pack(variants, env, trainer, stack_specs(specs), labels)


def agent_mesh(num_agents: int) -> Mesh | None:
    """A 1-D mesh over all devices (all hosts under jax.distributed) for the agent axis, or None
    on one device or when the agents do not split evenly over the devices."""
    devices = jax.devices()
    if len(devices) == 1:
        return None
    if num_agents % len(devices):
        tqdm.write(f"note: {num_agents} agents do not split evenly over {len(devices)} devices; "
                   "running on the first device only")
        return None
    return Mesh(np.array(devices), ("agents",))


def shard_agents(tree: Any, mesh: Mesh | None) -> Any:
    """Place every leaf's leading (agent) axis across the mesh; agents never communicate, so
    the compiled program runs each device's agents independently."""
    if mesh is None:
        return tree
    sharding = NamedSharding(mesh, PartitionSpec("agents"))
    return jax.device_put(tree, sharding)


def _variants_dump(variants: list[Variant]) -> list[dict[str, Any]]:
    return [{"name": v.name, "seeds": list(v.seeds), "config": C.to_dict(v.cfg)} for v in variants]


def read_variants(run_dir: Path) -> list[Variant]:
    """The variants a run directory was started with."""
    path = run_dir / "variants.yaml"
    if not path.is_file():
        raise RunError(f"{run_dir} holds no run (missing variants.yaml)")
    return [Variant(d["name"], C.from_dict(d["config"]), tuple(d["seeds"]))
            for d in yaml.safe_load(path.read_text())]


def _check_resume(saved: list[Variant], wanted: list[Variant]) -> None:
    """Only a longer horizon (train.episodes, never shorter) may change on resume."""
    if [v.name for v in saved] != [v.name for v in wanted] or [v.seeds for v in saved] != [
            v.seeds for v in wanted]:
        raise RunError("resume: the variants or seeds differ from the saved run")
    for s, w in zip(saved, wanted, strict=True):
        diff = [f for f in C.differing_fields(s.cfg, w.cfg) if f != "train.episodes"]
        if diff:
            raise RunError(f"resume: config differs from the saved run in {', '.join(diff)}; "
                           "only train.episodes (a longer horizon) may change")
        if w.cfg.train.episodes < s.cfg.train.episodes:
            raise RunError(f"resume: train.episodes {w.cfg.train.episodes} is shorter than the "
                           f"saved run's {s.cfg.train.episodes}")


class _StopFlag:
    """Turns SIGINT/SIGTERM into a request to stop after the current chunk."""

    def __init__(self):
        self.signum: int | None = None
        self._old = {}

    def __enter__(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._old[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum, _frame):
        if self.signum is not None:  # a second signal: stop now
            raise KeyboardInterrupt
        self.signum = signum
        tqdm.write(f"received {signal.Signals(signum).name}: finishing the current chunk, then "
                   "writing a checkpoint")

    def __exit__(self, *exc):
        for sig, old in self._old.items():
            signal.signal(sig, old)
        return False


def _divergence(summary: dict[str, np.ndarray], labels: list[str], chunk_start: int,
                chunk: int) -> str | None:
    """A message naming the first non-finite quantity, iteration and agent, or None."""
    names = ("critic_loss", "actor_loss", "q_mean")
    for i, label in enumerate(labels):
        bad = np.asarray(summary["first_nonfinite"])[i]
        hits = [(int(it), names[j]) for j, it in enumerate(bad) if it >= 0]
        if hits:
            it, what = min(hits)
            return f"non-finite {what} at iteration {it} of agent {i} ({label})"
        if not bool(np.asarray(summary["params_finite"])[i]):
            return (f"non-finite network parameters in agent {i} ({label}) during chunk {chunk} "
                    f"(iterations {chunk_start + 1}..{chunk_start + chunk})")
    return None


def train(variants: list[Variant], run_dir: str | Path, resume: bool = False,
          overwrite: bool = False, progress: bool = True) -> dict[str, Any]:
    """Train (or continue) the pack in `run_dir`; returns the summary written to summary.json."""
    run_dir = Path(run_dir)
    if resume:
        saved = read_variants(run_dir)
        _check_resume(saved, variants)
        if checkpointing.latest_step(run_dir / "checkpoints") is None:
            raise RunError(f"resume: {run_dir}/checkpoints holds no complete checkpoint")
    elif (run_dir / "variants.yaml").exists() and not overwrite:
        raise RunError(f"{run_dir} already holds a run; pass --resume to continue it or "
                       "--overwrite to replace it")
    elif overwrite and run_dir.exists():
        shutil.rmtree(run_dir)
    pack = build_pack(variants)
    cfg = pack.cfg
    mesh = agent_mesh(len(pack.labels))
    pack.specs = shard_agents(pack.specs, mesh)
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "variants.yaml").write_text(yaml.safe_dump(_variants_dump(variants),
                                                          sort_keys=False))
    C.save(cfg, run_dir / "config.yaml")

    mngr = checkpointing.manager(run_dir / "checkpoints", cfg.train.keep_checkpoints)
    L = cfg.chunk_iterations
    n_chunks = cfg.total_iterations // L
    t_start = time.perf_counter()
    state = shard_agents(pack.trainer.init(pack.specs), mesh)
    start_chunk = 0
    if resume:
        start_chunk = mngr.latest_step()
        meta = checkpointing.read_meta(mngr, start_chunk)
        state = shard_agents(checkpointing.restore(mngr, start_chunk, state), mesh)
        elapsed_before = meta.get("train_seconds", 0.0)
    else:
        elapsed_before = 0.0
    log = MetricsLog(run_dir, pack.labels, start_chunk if resume else None)
    t0 = time.perf_counter()
    compiled = pack.trainer.run_chunk.lower(state, pack.specs, L).compile()
    compile_s = time.perf_counter() - t0
    agents = len(pack.labels)
    env_steps_per_chunk = agents * cfg.train.num_envs * L

    def save(chunk: int) -> None:
        checkpointing.save(mngr, chunk, state, {
            "chunk": chunk, "iteration": chunk * L, "labels": pack.labels,
            "train_seconds": elapsed_before + time.perf_counter() - t_start,
            "variants": _variants_dump(variants)}, cfg.train.checkpoint_replay)

    bar = tqdm(total=n_chunks, initial=start_chunk, unit="chunk", disable=not progress,
               desc=f"{cfg.name} x{agents} agents", dynamic_ncols=True)
    last_summary: dict[str, np.ndarray] = {}
    train_s = 0.0
    with _StopFlag() as stop:
        for chunk in range(start_chunk, n_chunks):
            t0 = time.perf_counter()
            new_state, summary = compiled(state, pack.specs)
            summary = jax.device_get(summary)
            dt = time.perf_counter() - t0
            train_s += dt
            problem = _divergence(summary, pack.labels, chunk * L, L)
            if problem:
                bar.close()
                log.close()
                last = mngr.latest_step()
                keep = (f"last good checkpoint: {run_dir}/checkpoints/{last} (iteration {last * L})"
                        if last is not None else "no checkpoint was written before it")
                raise DivergenceError(f"training diverged: {problem}; {keep}")
            state = shard_agents(new_state, mesh)  # a no-op but for zero-size MJX fields
            log.write(chunk + 1, summary, {"wall_s": round(dt, 4),
                                           "env_steps_per_s": env_steps_per_chunk / dt})
            last_summary = summary
            bar.set_postfix(steps_s=f"{env_steps_per_chunk / dt:,.0f}",
                            r_true=f"{np.mean(summary['reward_true']):.2f}",
                            p=f"{np.mean(summary['expert_weight']):.2f}")
            bar.update(1)
            done = chunk + 1 == n_chunks
            if done or stop.signum is not None or (chunk + 1) % cfg.train.checkpoint_every == 0:
                save(chunk + 1)
            if stop.signum is not None and not done:
                bar.close()
                log.close()
                raise KeyboardInterrupt(
                    f"stopped after chunk {chunk + 1}/{n_chunks}; checkpoint written. Resume with:"
                    f" python train.py --resume {run_dir}")
    bar.close()
    log.close()
    save_policy(run_dir, state, pack)
    summary = {
        "name": cfg.name, "labels": pack.labels, "agents": agents,
        "num_envs": cfg.train.num_envs, "chunks": n_chunks, "iterations": n_chunks * L,
        "env_steps_per_agent": int(np.asarray(last_summary.get("env_steps", [0]))[0]) if
        last_summary else None,
        "episodes_per_agent": [int(x) for x in np.asarray(last_summary.get("episodes", []))],
        "compile_s": compile_s, "train_s_this_session": train_s,
        "env_steps_per_s": (env_steps_per_chunk * (n_chunks - start_chunk) / train_s
                            if train_s else None),
        "wall_s_this_session": time.perf_counter() - t_start,
        "device": str(jax.devices()[0].device_kind), "devices": jax.device_count(),
        "sharded_over_devices": mesh is not None,
        "final": {k: np.asarray(v).tolist() for k, v in last_summary.items()
                  if k not in ("first_nonfinite",)},
    }
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=1, default=str))
    if cfg.train.evaluate:
        from kamma_jax.evaluate import evaluate_run
        finished = LoadedRun(cfg, pack.env, pack.trainer, pack.specs, pack.labels,
                             state.agent.policy_params, history(run_dir / "metrics.csv", agents))
        summary["eval"] = evaluate_run(run_dir, finished)["summary"]
    return summary


def save_policy(run_dir: Path, state: TrainState, pack: Pack) -> None:
    """The final actors (stacked over agents) and what is needed to use them."""
    import orbax.checkpoint as ocp

    path = (run_dir / "policy").absolute()
    ckpt = ocp.StandardCheckpointer()
    ckpt.save(path, jax.device_get(state.agent.policy_params), force=True)
    ckpt.wait_until_finished()
    (run_dir / "policy.json").write_text(json.dumps({
        "labels": pack.labels, "hidden": list(pack.cfg.agent.hidden),
        "action_dims": [int(m.sum()) for m in np.asarray(pack.specs.action_mask)],
        "observation": "v_cmd, omega_cmd, e_v, e_omega, a_v, a_omega",
        "output": "sigmoid slots in [0, 1] of the normalised observation ((obs - mean) / std, "
                  "std floored at 1e-3); first action_dim slots used, torque = T_min + u "
                  "(T_max - T_min) through the 1D/2D/4D wheel mapping"}, indent=1))


@dataclass
class LoadedRun:
    """A run directory's pack with its latest actors and logged history (for evaluation)."""

    cfg: C.ExperimentConfig
    env: SkidSteerEnv
    trainer: Trainer
    specs: AgentSpec
    labels: list[str]
    policy_params: Any
    history: list[dict[str, np.ndarray]]


def load_run(run_dir: Path) -> LoadedRun:
    """Rebuild a run's pack and restore its latest checkpoint."""
    pack = build_pack(read_variants(run_dir))
    mngr = checkpointing.manager(run_dir / "checkpoints", pack.cfg.train.keep_checkpoints)
    step = mngr.latest_step()
    if step is None:
        raise RunError(f"{run_dir}/checkpoints holds no complete checkpoint to evaluate")
    state = checkpointing.restore(mngr, step, pack.trainer.init(pack.specs))
    return LoadedRun(pack.cfg, pack.env, pack.trainer, pack.specs, pack.labels,
                     state.agent.policy_params, history(run_dir / "metrics.csv", len(pack.labels)))
