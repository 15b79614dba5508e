"""Packs: variants x seeds that share one compiled program, built from configs or from a run
directory, with their agents laid out over the devices."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax
import numpy as np
import orbax.checkpoint as ocp
from jax.sharding import Mesh, NamedSharding, PartitionSpec
from tqdm import tqdm

from kamma_jax import checkpointing
from kamma_jax import config as C
from kamma_jax.envs import SkidSteerEnv
from kamma_jax.errors import UserError, one_line
from kamma_jax.run_logging import history
from kamma_jax.rundir import RunDir, Variant, read_json, read_variants
from kamma_jax.trainer import AgentSpec, Trainer, TrainState, actor_period, stack_specs

STATIC_AGENT_FIELDS = ("hidden", "actor_lr", "critic_lr", "batch_size", "updates_per_step",
                       "n_step", "learning_starts", "critic_heads", "fine_inputs")


def single(cfg: C.ExperimentConfig) -> list[Variant]:
    """The pack of `train.py`: one variant, `num_seeds` consecutive seeds."""
    seeds = tuple(cfg.train.seed + i for i in range(cfg.train.num_seeds))
    return [Variant(cfg.name, cfg, seeds)]


def shape_key(cfg: C.ExperimentConfig) -> tuple:
    """Everything that fixes array shapes or compiled constants; packs must agree on it."""
    return (cfg.robot, dataclasses.replace(cfg.task, action_dim=4), cfg.randomization,
            tuple(getattr(cfg.agent, f) for f in STATIC_AGENT_FIELDS), cfg.train.num_envs,
            cfg.total_iterations, cfg.chunk_iterations, cfg.probe.envs)


def make_env(cfg: C.ExperimentConfig) -> SkidSteerEnv:
    """The four-wheel env the trainer drives (learner action spaces are embedded in it)."""
    return SkidSteerEnv(cfg.robot, dataclasses.replace(cfg.task, action_dim=4), cfg.randomization)


def nominal_env(cfg: C.ExperimentConfig) -> SkidSteerEnv:
    """The env of the SPEC §7 ramp and of sim-to-sim: cfg's robot with its training randomisation
    off, so runs trained with and without DR are measured on the same robot."""
    return make_env(dataclasses.replace(cfg, randomization=C.Randomization()))


def measured_env(cfg: C.ExperimentConfig, env: SkidSteerEnv) -> SkidSteerEnv:
    """The env a run's policies are measured and rolled out on: the trainer's `env`, or the
    nominal one where training randomised it (built only then)."""
    return nominal_env(cfg) if cfg.randomization.enabled else env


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
        raise UserError("no variants to train")
    base = variants[0].cfg
    for v in variants[1:]:
        if shape_key(v.cfg) != shape_key(base):
            diff = [f for f in C.differing_fields(base, v.cfg)
                    if f.split(".")[0] in ("robot", "train", "randomization") or f.split(".")[-1] in
                    (*STATIC_AGENT_FIELDS, "critics", "core") or f == "probe.envs"]
            raise UserError(f"variant {v.name!r} cannot share a program with {variants[0].name!r}:"
                            f" {', '.join(diff)} differ")
    allocated = max(v.cfg.agent.replay_capacity for v in variants)
    env = make_env(base)
    trainer = Trainer(env, base, allocated, actor_period(v.cfg.agent for v in variants),
                      any(v.cfg.agent.smoothing for v in variants),
                      any(v.cfg.agent.critic_privileged for v in variants))
    specs, labels = [], []
    for v in variants:
        for s in v.seeds:
            specs.append(AgentSpec.from_config(v.cfg, s))
            labels.append(f"{v.name}/seed{s}")
    return Pack(variants, env, trainer, stack_specs(specs), labels)


def agent_mesh(num_agents: int) -> Mesh | None:
    """A 1-D mesh over all devices (all processes' under jax.distributed) for the agent axis, or
    None on one device or when the agents do not split evenly over one process's devices (then
    they all run on the first); several processes refuse agents that do not split evenly."""
    devices = jax.devices()
    if len(devices) == 1:
        return None
    if num_agents % len(devices) and jax.process_count() > 1:
        raise UserError(f"{num_agents} agents do not split evenly over the {len(devices)} devices "
                        f"of {jax.process_count()} processes; train a multiple of "
                        f"{len(devices)} agents (e.g. --seeds) or start fewer processes")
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


@dataclass
class LoadedRun:
    """A run directory's pack with its latest policies and logged history (for evaluation)."""

    cfg: C.ExperimentConfig
    env: SkidSteerEnv
    trainer: Trainer
    specs: AgentSpec
    labels: list[str]
    policy_params: Any
    history: list[dict[str, np.ndarray]]
    iterations: int
    """Training iterations behind these policies."""
    last_params: Any = None
    """The online actors behind averaged policies (`agent.policy_average_steps`), where some
    agent averages and the run still has its state; evaluated beside the shipped ones."""


def last_actors(pack: Pack, state: TrainState) -> Any:
    """The online actors of `state` where some variant of `pack` ships an average of them, else
    None (then the shipped policies are these actors)."""
    averaging = any(v.cfg.agent.policy_average_steps > 0 for v in pack.variants)
    return state.agent.policy_params if averaging else None


def restore_policy(run: RunDir, pack: Pack) -> Any:
    """The run's saved final policies (RUN_DIR/policy), stacked over its agents."""
    if not run.policy.is_dir():
        raise UserError(f"{run.root} has no saved policy yet (it is written when training "
                        f"ends); finish the run with python train.py --resume {run.root}")
    template = jax.eval_shape(pack.trainer.init, pack.specs).agent.shipped_params
    again = f"delete it and run python train.py --resume {run.root} to write it again"
    try:
        params = ocp.StandardCheckpointer().restore(run.policy.absolute(), template)
    except Exception as err:  # orbax raises many types for unreadable files
        raise UserError(f"{run.policy} is unreadable ({type(err).__name__}: {one_line(err)}); "
                        f"{again}") from None
    info = read_json(run.policy_info) if run.policy_info.is_file() else {}
    if not isinstance(info, dict):  # the weights cannot be checked against their sum
        raise UserError(f"{run.policy_info} is unreadable or not a JSON object; {again}")
    if "checksum" in info and checkpointing.tree_crc32(params) != info["checksum"]:
        raise UserError(f"{run.policy} is corrupt: its weights do not match the checksum in "
                        f"{run.policy_info.name}; {again}")
    return params


def policy_iterations(run: RunDir, metrics: list[dict[str, np.ndarray]],
                      chunk_iterations: int) -> int:
    """Training iterations behind a checkpoint-free run's policy: summary.json's count, or, where
    the run ended before writing it (a cut-off device call), its last logged chunk's."""
    if run.summary.is_file():
        summary = read_json(run.summary)
        if not isinstance(summary, dict) or "iterations" not in summary:
            raise UserError(f"{run.summary} is unreadable or lacks 'iterations' and {run.checkpoints}"
                            f" holds no checkpoint to count them from; restore the file from a copy")
        return int(summary["iterations"])
    chunks = [m["chunk"] for m in metrics if m.get("chunk") is not None and m["chunk"].size]
    if not chunks:
        raise UserError(f"{run.root} has a policy but neither summary.json nor a logged chunk in "
                        f"{run.metrics} to count its training iterations from")
    return int(max(c.max() for c in chunks)) * chunk_iterations


def load_run(run_dir: str | Path) -> LoadedRun:
    """Rebuild a run's pack and restore its latest checkpoint, or, where the checkpoints were
    pruned from a finished run (results directories keep only policy/), its final policies."""
    run = RunDir(run_dir)
    pack = build_pack(read_variants(run))
    metrics = history(run.metrics, len(pack.labels))
    step = checkpointing.latest_step(run.checkpoints)
    if step is None:
        if not run.policy.is_dir():
            raise UserError(f"{run.checkpoints} holds no complete checkpoint yet; let the run "
                            f"write one (python train.py --resume {run.root})")
        params, last = restore_policy(run, pack), None  # the online actors went with the state
        iterations = policy_iterations(run, metrics, pack.cfg.chunk_iterations)
    else:
        mngr = checkpointing.manager(run.checkpoints, pack.cfg.train.keep_checkpoints)
        state = checkpointing.restore(mngr, step, pack.trainer.init(pack.specs))
        params, last = state.agent.shipped_params, last_actors(pack, state)
        iterations = step * pack.cfg.chunk_iterations
    return LoadedRun(pack.cfg, pack.env, pack.trainer, pack.specs, pack.labels, params, metrics,
                     iterations, last)
