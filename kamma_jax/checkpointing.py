"""Orbax checkpoints of the whole training state, written atomically, the last K kept.

Under jax.distributed every process writes its own agents' shards into the same checkpoint
(orbax multi-process: one folder per step, `ocdbt.process_I/` per process, process 0 writes the
metadata and commits); any process count, one included, restores it.

A single-process save also stores a CRC-32 of each item's arrays in the metadata and a restore
checks it: orbax's zstd chunks carry no checksum, so a flipped byte in a data file would
otherwise restore as silently different weights (measured: docs/reliability.md).
"""

from __future__ import annotations

import logging
import zlib
from pathlib import Path
from typing import Any

import jax
import numpy as np
import orbax.checkpoint as ocp

from kamma_jax.errors import UserError, one_line, only_main_thread_output
from kamma_jax.trainer import TrainState


class CheckpointError(UserError):
    """A checkpoint cannot be written, or is missing, incomplete, corrupt or from another
    configuration."""


def manager(directory: Path, keep: int) -> ocp.CheckpointManager:
    """Synchronous manager: each save is finished (and atomically renamed) before we go on."""
    options = ocp.CheckpointManagerOptions(max_to_keep=keep, enable_async_checkpointing=False,
                                           create=True)
    return ocp.CheckpointManager(Path(directory).absolute(), options=options)


def _flat(tree: Any) -> dict[str, Any]:
    """Leaves by their tree path; zero-size leaves (unused MuJoCo fields) are left out."""
    leaves = jax.tree_util.tree_flatten_with_path(tree)[0]
    return {jax.tree_util.keystr(p): x for p, x in leaves if x.size}


def _unflat(template: Any, flat: dict[str, Any]) -> Any:
    paths, treedef = jax.tree_util.tree_flatten_with_path(template)
    return treedef.unflatten([flat.get(jax.tree_util.keystr(p), x) for p, x in paths])


def _split(state: TrainState, with_replay: bool) -> dict[str, Any]:
    items = {"state": _flat(state.replace(replay=state.replay.replace(data=None)))}
    if with_replay:
        items["replay"] = _flat(state.replay.data)
    return items


def tree_crc32(tree: Any) -> int:
    """CRC-32 of a tree's leaf paths and bytes (host copies), in JAX's flattening order (dict
    keys sorted, so a tree orbax restores as a dict gives the same sum)."""
    crc = 0
    for path, x in jax.tree_util.tree_flatten_with_path(jax.device_get(tree))[0]:
        crc = zlib.crc32(jax.tree_util.keystr(path).encode(), crc)
        crc = zlib.crc32(np.ascontiguousarray(x).view(np.uint8), crc)
    return crc


def save(mngr: ocp.CheckpointManager, step: int, state: TrainState, meta: dict[str, Any],
         with_replay: bool) -> None:
    """Write `state` (optionally without the replay items) and JSON metadata under `step`; every
    process calls it with the global (agent-sharded) state, one process with host copies."""
    single = jax.process_count() == 1
    items = _split(jax.device_get(state) if single else state, with_replay)
    args = {k: ocp.args.StandardSave(v) for k, v in items.items()}
    meta = {k: v for k, v in meta.items() if k != "checksums"}  # a resumed run's old ones
    if single:
        meta["checksums"] = {k: tree_crc32(v) for k, v in items.items()}
    args["meta"] = ocp.args.JsonSave(meta)
    absl_log = logging.getLogger("absl")  # orbax logs a failed write's traceback from its thread
    level = absl_log.level
    absl_log.setLevel(logging.CRITICAL)
    try:
        mngr.save(step, args=ocp.args.Composite(**args))
        mngr.wait_until_finished()
    except Exception as err:  # a full disk or a lost mount surfaces as many types
        raise CheckpointError(f"writing checkpoint {step} to {mngr.directory} failed "
                              f"({type(err).__name__}: {one_line(err)})") from err
    finally:
        absl_log.setLevel(level)


def latest_step(directory: Path) -> int | None:
    """Latest complete checkpoint step under `directory`, or None (read from the folder alone:
    no manager, so no wait for other processes)."""
    if not Path(directory).is_dir():
        return None
    return max(ocp.path.step.checkpoint_steps(Path(directory).absolute()), default=None)


def restore(mngr: ocp.CheckpointManager, step: int, template: TrainState) -> TrainState:
    """Restore checkpoint `step` into the structure of `template` (a freshly initialised state)."""
    return restore_with_meta(mngr, step, template)[0]


def restore_with_meta(mngr: ocp.CheckpointManager, step: int,
                      template: TrainState) -> tuple[TrainState, dict[str, Any]]:
    """Checkpoint `step` restored into the structure of `template`, and its JSON metadata (one
    read of the step's folder).

    Without stored replay items the template's empty buffer is kept (count reset to 0). Where the
    metadata holds checksums (single-process saves) and this is one process, they are checked.
    """
    has_replay = (Path(mngr.directory) / str(step) / "replay").exists()
    abstract = jax.tree.map(ocp.utils.to_shape_dtype_struct, _split(template, has_replay))
    args = {k: ocp.args.StandardRestore(v) for k, v in abstract.items()}
    args["meta"] = ocp.args.JsonRestore()
    bad = (f"checkpoint {step} in {mngr.directory} is incomplete, corrupt or from another kamma_jax "
           "version ({}); delete that step's folder to fall back to an earlier one")
    try:
        with only_main_thread_output():
            out = mngr.restore(step, args=ocp.args.Composite(**args))
    except Exception as err:
        raise CheckpointError(bad.format(f"{type(err).__name__}: {one_line(err)}")) from err
    stored = out["meta"].get("checksums")
    if stored and jax.process_count() == 1:
        wrong = [k for k in abstract if tree_crc32(out[k]) != stored.get(k)]
        if wrong:
            raise CheckpointError(bad.format(f"the {' and '.join(wrong)} arrays do not match the "
                                             "checksum written with them"))
    state = _unflat(template.replace(replay=template.replay.replace(data=None)), out["state"])
    if has_replay:
        data = _unflat(template.replay.data, out["replay"])
        return state.replace(replay=state.replay.replace(data=data)), out["meta"]
    return state.replace(replay=template.replay), out["meta"]
