"""One pack trained by several processes (hosts) together under `jax.distributed`.

Every process runs the same command; the agents are sharded over one global mesh of all
processes' devices, so each process steps, updates and stores only its own agents. Process 0
writes the run directory's files (metrics, progress, policy, evaluation, summary, results); all
processes write their agents' shards of each checkpoint together (orbax multi-process) and read
the same run directory, which must be on a filesystem they share. Without any of the flags or
environment variables below nothing here does anything: a one-process run is unchanged.

Joined when `--coordinator HOST:PORT --num-processes N --process-id I` are given, or the
environment variables `JAX_COORDINATOR_ADDRESS`, `JAX_NUM_PROCESSES`, `JAX_PROCESS_ID` (what
`python -m kamma_jax.launch` sets), or inside a SLURM step of more than one task (jax detects
the coordinator, process count and id itself). See docs/scaling.md.
"""

from __future__ import annotations

import argparse
import os
from typing import Any

from kamma_jax.errors import UserError, one_line

ENV = {"coordinator": "JAX_COORDINATOR_ADDRESS", "num_processes": "JAX_NUM_PROCESSES",
       "process_id": "JAX_PROCESS_ID"}


def add_flags(ap: argparse.ArgumentParser) -> None:
    """The launcher flags (no config field: they say where the process runs, not what it
    trains, so a run may be resumed with another process count)."""
    g = ap.add_argument_group("several processes (docs/scaling.md; default: one process, or "
                              "what SLURM or the JAX_* environment variables say)")
    g.add_argument("--coordinator", metavar="HOST:PORT",
                   help=f"process 0's address and a free port [{ENV['coordinator']}]")
    g.add_argument("--num-processes", type=int, metavar="N",
                   help=f"how many processes train together [{ENV['num_processes']}]")
    g.add_argument("--process-id", type=int, metavar="I",
                   help=f"this process's index, 0..N-1 [{ENV['process_id']}]")


def _setting(args: argparse.Namespace, name: str) -> Any:
    """A launcher flag, else its environment variable (integers parsed), else None."""
    given = getattr(args, name, None)
    if given is not None:
        return given
    raw = os.environ.get(ENV[name])
    if raw is None or name == "coordinator":
        return raw
    try:
        return int(raw)
    except ValueError:
        raise UserError(f"{ENV[name]}={raw!r} is not an integer") from None


def initialize(args: argparse.Namespace) -> None:
    """Join the other processes if the flags, the environment or SLURM say there are any; call it
    before JAX computes anything."""
    coordinator, n, i = (_setting(args, k) for k in ENV)
    slurm = "SLURM_STEP_NODELIST" in os.environ and int(os.environ.get("SLURM_NTASKS", 1)) > 1
    if coordinator is None and n is None and i is None and not slurm:
        return
    if not slurm:
        missing = [f"--{k.replace('_', '-')} ({ENV[k]})" for k, v in
                   zip(ENV, (coordinator, n, i), strict=True) if v is None]
        if missing:
            raise UserError(f"several processes need --coordinator, --num-processes and "
                            f"--process-id (or their environment variables); missing "
                            f"{', '.join(missing)}")
        if n < 1 or not 0 <= i < n:
            raise UserError(f"--process-id must be in 0..{n - 1} for --num-processes {n}, got {i}")
        if n == 1:
            return
    import jax

    jax.config.update("jax_cpu_collectives_implementation", "gloo")  # CPU collectives across
    try:                                                              # processes (unused on GPU)
        jax.distributed.initialize(coordinator, n, i)
    except (RuntimeError, ValueError) as err:
        raise UserError(f"jax.distributed.initialize failed ({one_line(err)}); check that every "
                        "process has the same --coordinator and --num-processes") from None


def count() -> int:
    """The number of processes training together (1 without jax.distributed)."""
    import jax

    return jax.process_count()


def primary() -> bool:
    """Whether this process writes the run directory's files and prints (process 0)."""
    import jax

    return jax.process_index() == 0


def barrier(name: str) -> None:
    """Wait until every process got here (nothing to wait for with one process)."""
    if count() > 1:
        from jax.experimental import multihost_utils

        multihost_utils.sync_global_devices(name)


def gather(tree: Any) -> Any:
    """Numpy copies of agent-sharded arrays on every process: all agents, from all processes."""
    import jax

    if count() == 1:
        return jax.device_get(tree)
    from jax.experimental import multihost_utils

    return multihost_utils.process_allgather(tree, tiled=True)


def any_process(flag: bool) -> bool:
    """Whether `flag` is true on any process, agreed by all (e.g. a signal only some got)."""
    if count() == 1:
        return flag
    import numpy as np
    from jax.experimental import multihost_utils

    return bool(multihost_utils.process_allgather(np.array([flag]), tiled=True).any())
