"""Train a pack of agents (one or more variants x seeds) in one compiled program, end to end:
refuse what cannot train, compile, train chunk by chunk with progress, log, checkpoint, stop
cleanly on a signal at any moment, stop on divergence, save the policies, evaluate and write the
summary. `train(..., resume=True)` continues a run directory left in any state."""

from __future__ import annotations

import shutil
import signal
import sys
import time
from pathlib import Path
from typing import Any

import jax
import numpy as np
from tqdm import tqdm

from kamma_jax import checkpointing, distributed
from kamma_jax import config as C
from kamma_jax.errors import UserError, one_line
from kamma_jax.evaluate import evaluate_run
from kamma_jax.packs import LoadedRun, Pack, agent_mesh, build_pack, last_actors, shard_agents
from kamma_jax.run_logging import MetricsLog, history
from kamma_jax.rundir import RunDir, Variant, read_json, read_variants, write_json, write_variants
from kamma_jax.trainer import CPU_SAFE_BATCH, TrainState, cpu_lapack_may_hang

UPDATE_WARNING_FRACTION = 0.5
"""A run that did fewer than this fraction of its configured gradient updates is flagged."""

class DivergenceError(Exception):
    """Training produced non-finite numbers; the last good checkpoint is kept."""


class Stopped(KeyboardInterrupt):
    """A signal stopped the run; the message says where and how to resume."""


def say(message: str) -> None:
    """A status line on stderr that does not break the progress bar (process 0 only)."""
    if distributed.primary():
        tqdm.write(message, file=sys.stderr)


class StopFlag:
    """Turns SIGINT and SIGTERM into a clean stop at any moment.

    While `deferring` (the training loop) the first signal is noted and the run stops after the
    current chunk and its checkpoint; a second one stops at once. Elsewhere (start-up,
    compilation, saving the policies, evaluation) a signal stops at once: nothing done there is
    lost, because every file is written whole or not at all and a resumed run redoes that step.
    Python runs the handler wherever the main thread is, and where that is a callback whose
    exceptions are ignored (JAX's garbage-collection hook during compilation) the stop would be
    lost; so such a stop is also noted, and the next change of `phase` stops on it.
    """

    def __init__(self) -> None:
        self.signum: int | None = None
        self.deferring = False
        self._phase = "while starting"
        self._stopped: int | None = None
        self._old: dict[int, Any] = {}

    @property
    def phase(self) -> str:
        """Where the run is, for the stop message ("while compiling", ...)."""
        return self._phase

    @phase.setter
    def phase(self, phase: str) -> None:
        if self._stopped is not None:
            raise KeyboardInterrupt(signal.Signals(self._stopped).name)
        self._phase = phase

    def __enter__(self) -> StopFlag:
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._old[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum: int, _frame: Any) -> None:
        name = signal.Signals(signum).name
        if self.deferring and self.signum is None:
            self.signum = signum
            say(f"received {name}: finishing the current chunk, then writing a checkpoint "
                "(a second signal stops at once)")
            return
        self._stopped = signum
        raise KeyboardInterrupt(name)

    def __exit__(self, *exc: Any) -> bool:
        for sig, old in self._old.items():
            signal.signal(sig, old)
        return False


def check_can_update(variants: list[Variant]) -> None:
    """Refuse a configuration whose run would end before its first gradient update."""
    for v in variants:
        c = v.cfg
        first = max(c.agent.learning_starts, c.agent.batch_size)
        stored = c.total_iterations * c.train.num_envs
        if first > stored:
            which = "agent.learning_starts" if first == c.agent.learning_starts else "agent.batch_size"
            raise UserError(
                f"{v.name}: no gradient update would ever happen: updates start once {which} "
                f"({first}) transitions are stored, but the run stores only {stored} "
                f"({c.total_iterations} iterations x train.num_envs {c.train.num_envs} for "
                f"train.episodes {c.train.episodes}); raise train.episodes to at least "
                f"{-(-first // c.robot.episode_steps)} or lower {which}")


def _resumable(run: RunDir, saved: list[Variant], wanted: list[Variant]) -> list[Variant]:
    """The variants to continue with: only train.episodes may change, and only grow; the chunk
    length stays the saved run's so that checkpoint N still means N chunks."""
    if [(v.name, v.seeds) for v in saved] != [(v.name, v.seeds) for v in wanted]:
        raise UserError(f"{run.root} holds variants {[v.name for v in saved]} with seeds "
                        f"{[list(v.seeds) for v in saved]}, not the requested ones; use another "
                        "run directory or --overwrite")
    out = []
    for s, w in zip(saved, wanted, strict=True):
        diff = [f for f in C.differing_fields(s.cfg, w.cfg) if f != "train.episodes"]
        if diff:
            raise UserError(f"resume {run.root}: config differs from the saved run in "
                            f"{', '.join(diff)}; only train.episodes (a longer run) may change; "
                            "use another run directory or --overwrite to change anything else")
        if w.cfg.train.episodes < s.cfg.train.episodes:
            raise UserError(f"resume {run.root}: train.episodes {w.cfg.train.episodes} is "
                            f"shorter than the saved run's {s.cfg.train.episodes}")
        cfg = C.override(w.cfg, [f"train.chunk_iterations={s.cfg.chunk_iterations}"])
        out.append(Variant(w.name, cfg, w.seeds))
    return out


# What a finished run's summary must hold for the grid's tables and the "complete" message.
FINISHED_SUMMARY_KEYS = ("agents", "chunks", "compile_s", "train_s", "env_steps_per_s")


def _finished(run: RunDir, variants: list[Variant]) -> dict[str, Any] | None:
    """The summary of a run that finished with exactly these variants (marked reused), else
    None."""
    summary = read_json(run.summary)
    cfg = variants[0].cfg
    if (summary is None or summary.get("iterations") != cfg.total_iterations
            or not run.policy.is_dir() or (cfg.train.evaluate and not run.eval.is_file())):
        return None
    if missing := [k for k in FINISHED_SUMMARY_KEYS if k not in summary]:
        raise UserError(f"{run.summary} lacks {', '.join(map(repr, missing))} (written by hand or "
                        "by an older version?); add them, or pass --overwrite to train again")
    return {**summary, "reused": True}


def train(variants: list[Variant], run_dir: str | Path, resume: bool = False, overwrite: bool = False,
          progress: bool = True, resume_command: str | None = None) -> dict[str, Any]:
    """Train (or continue) the pack in `run_dir`; returns the summary written to summary.json.

    `resume_command` is what the stop message tells the user to run (default: train.py's).
    """
    run = RunDir(run_dir)
    again = resume_command or f"python train.py --resume {run.root}"
    if distributed.count() > 1:
        again += f" (with {distributed.count()} processes)"
    with StopFlag() as stop:
        try:
            return _train(variants, run, resume, overwrite, progress, stop, again)
        except Stopped:
            raise
        except KeyboardInterrupt as sig:
            name = str(sig) or "SIGINT"
            if not run.is_run():
                raise Stopped(f"stopped ({name}) before the run directory was written; nothing "
                              "to resume: start the run again") from None
            step = checkpointing.latest_step(run.checkpoints)
            where = f"from checkpoint {step}" if step else "from the start (no chunk was saved)"
            raise Stopped(f"stopped ({name}) {stop.phase}; the run continues {where}. Resume "
                          f"with: {again}") from None


def _train(variants: list[Variant], run: RunDir, resume: bool, overwrite: bool, progress: bool,
           stop: StopFlag, again: str) -> dict[str, Any]:
    check_can_update(variants)
    if resume:
        variants = _resumable(run, read_variants(run), variants)
        done = _finished(run, variants)
        if done is not None:
            say(f"{run.root} is complete ({done['chunks']} chunks, "
                f"{variants[0].cfg.train.episodes} episodes per agent): nothing to do. To train "
                f"longer, add --episodes N with N > {variants[0].cfg.train.episodes}")
            return done
    elif run.is_run() and not overwrite:
        raise UserError(f"{run.root} already holds a run; pass --resume {run.root} to continue it "
                        "or --overwrite to replace it")
    mesh = agent_mesh(sum(len(v.seeds) for v in variants))
    distributed.barrier("run directory checked")  # before process 0 changes what others read
    t_session = time.perf_counter()
    if distributed.primary():
        _write_start(run, variants, overwrite)
    distributed.barrier("run directory written")

    pack = build_pack(variants)
    cfg = pack.cfg
    L = cfg.chunk_iterations
    n_chunks = cfg.total_iterations // L
    agents = len(pack.labels)
    pack.specs = shard_agents(pack.specs, mesh)
    mngr = checkpointing.manager(run.checkpoints, cfg.train.keep_checkpoints)
    start = mngr.latest_step() or 0
    say(f"{cfg.name}: {agents} agent(s) x {cfg.train.num_envs} envs, {n_chunks} chunks of {L} "
        f"iterations" + (f"; continuing after chunk {start}" if start else ""))
    if cpu_batch_may_hang(agents):
        say(f"warning: {agents} agents in one program on the CPU with jax {jax.__version__} "
            f"step more than {CPU_SAFE_BATCH} envs in one batch even one env at a time, which "
            "may hang at 0 % CPU (a jaxlib < 0.11 race in batched LAPACK; docs/training.md); "
            "one core (taskset -c 0 python ...), fewer agents per program (the grid's --max-agents), a GPU "
            "or jax >= 0.11 avoid it")
    state, meta = shard_agents(pack.trainer.init(pack.specs), mesh), {}
    if start:
        state, meta = checkpointing.restore_with_meta(mngr, start, state)
        state = shard_agents(state, mesh)
    train_s, compile_s = meta.get("train_s", 0.0), meta.get("compile_s")
    sessions = meta.get("sessions", 0) + 1
    if start < n_chunks:
        stop.phase = "while compiling"
        say("compiling the training program (tens of seconds on a CPU)…")
        t0 = time.perf_counter()
        compiled = pack.trainer.chunk_program(mesh).lower(state, pack.specs, L).compile()
        compile_s = time.perf_counter() - t0
        say(f"compiled in {compile_s:.1f} s")
        stop.phase = "while training"
        stop.deferring = True
        try:
            state, train_s = _loop(pack, run, state, compiled, mngr, start, n_chunks, train_s,
                                   {"compile_s": compile_s, "sessions": sessions}, progress,
                                   stop, again, mesh)
        finally:
            stop.deferring = False

    stop.phase = "while saving the policies"
    save_policy(run, state, pack)
    summary = _summary(run, pack, train_s, compile_s, sessions, t_session, mesh is not None)
    for warning in summary["warnings"]:
        say(f"warning: {warning}")
    earlier = read_json(run.eval)
    if cfg.train.evaluate and start == n_chunks and earlier and (
            earlier.get("iterations") == cfg.total_iterations):
        summary["eval"] = earlier["summary"]  # stopped after evaluating the same final state
    elif cfg.train.evaluate:
        stop.phase = "while evaluating"
        say(f"evaluating {agents} agent(s) on the SPEC §7 ramp ({cfg.train.eval_commands} "
            "commands from rest)…")
        t0 = time.perf_counter()
        finished = LoadedRun(cfg, pack.env, pack.trainer, pack.specs, pack.labels,
                             state.agent.shipped_params, history(run.metrics, agents),
                             cfg.total_iterations, last_actors(pack, state))
        summary["eval"] = evaluate_run(run.root, finished)["summary"]
        say(f"evaluated in {time.perf_counter() - t0:.1f} s")
    if distributed.primary():
        write_json(run.summary, summary)  # last: its presence marks the run finished
    distributed.barrier("run finished")  # the others may now read eval.json and summary.json
    return summary


def _write_start(run: RunDir, variants: list[Variant], overwrite: bool) -> None:
    """Start (or restart) the run directory: replaced with `overwrite`, variants written."""
    try:
        if overwrite and run.root.exists():
            shutil.rmtree(run.root)
        run.root.mkdir(parents=True, exist_ok=True)
        write_variants(run, variants)
        run.summary.unlink(missing_ok=True)  # from a shorter horizon: the run is not finished
    except OSError as err:
        raise UserError(f"cannot write the run directory {run.root}: {one_line(err)}") from None


def _loop(pack: Pack, run: RunDir, state: TrainState, compiled: Any, mngr: Any, start: int,
          n_chunks: int, train_s: float, meta: dict[str, Any], progress: bool, stop: StopFlag,
          again: str, mesh: Any) -> tuple[TrainState, float]:
    """Chunks `start`..`n_chunks` with logging, checkpoints, the divergence guard and the stop
    flag; returns the final state and the training seconds summed over all sessions."""
    cfg = pack.cfg
    L = cfg.chunk_iterations
    env_steps_per_chunk = len(pack.labels) * cfg.train.num_envs * L
    log = MetricsLog(run.root, pack.labels, start) if distributed.primary() else None
    bar = tqdm(total=n_chunks, initial=start, unit="chunk",
               disable=not progress or not distributed.primary(),
               desc=f"{cfg.name} x{len(pack.labels)}", dynamic_ncols=True)
    try:
        for chunk in range(start, n_chunks):
            t0 = time.perf_counter()
            new_state, summary = compiled(state, pack.specs)
            summary = distributed.gather(summary)
            stopping = distributed.any_process(stop.signum is not None)
            dt = time.perf_counter() - t0
            train_s += dt
            problem = _divergence(summary, pack.labels, chunk * L, L)
            if problem:
                last = mngr.latest_step()
                keep = (f"last good checkpoint: {run.checkpoints}/{last} (iteration {last * L})"
                        if last is not None else "no checkpoint was written before it")
                raise DivergenceError(f"training diverged: {problem}; {keep}")
            state = shard_agents(new_state, mesh)  # a no-op but for zero-size MJX fields
            if log:
                log.write(chunk + 1, summary, {"wall_s": round(dt, 4),
                                               "env_steps_per_s": env_steps_per_chunk / dt})
            bar.set_postfix({"env steps/s": f"{env_steps_per_chunk / dt:,.0f}",
                             "reward": f"{np.mean(summary['reward_true']):.2f}",
                             "expert p": f"{np.mean(summary['expert_weight']):.2f}"})
            bar.update(1)
            done = chunk + 1 == n_chunks
            if done or stopping or (chunk + 1) % cfg.train.checkpoint_every == 0:
                checkpointing.save(mngr, chunk + 1, state, {
                    "chunk": chunk + 1, "iteration": (chunk + 1) * L, "labels": pack.labels,
                    "train_s": train_s, **meta}, cfg.train.checkpoint_replay)
            if stopping and not done:
                raise Stopped(f"stopped after chunk {chunk + 1}/{n_chunks}; checkpoint written. "
                              f"Resume with: {again}")
    except checkpointing.CheckpointError as err:
        last = mngr.latest_step()
        raise UserError(f"{err}; free space (or fix the folder's permissions) and resume with: "
                        f"{again} (continues from checkpoint {last or 0})") from None
    finally:
        bar.close()
        if log:
            log.close()
    return state, train_s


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


def update_warnings(pack: Pack, updates_done: list[int], sessions: int) -> list[str]:
    """One line per agent that did far fewer gradient updates than configured."""
    cfg = pack.cfg
    configured = cfg.total_iterations * cfg.agent.updates_per_step
    wait = -(-max(cfg.agent.learning_starts, cfg.agent.batch_size) // cfg.train.num_envs)
    out = []
    for label, done in zip(pack.labels, updates_done, strict=True):
        if done < UPDATE_WARNING_FRACTION * configured:
            why = (f"updates wait for agent.learning_starts {cfg.agent.learning_starts} stored "
                   f"transitions, {wait} of the {cfg.total_iterations} iterations")
            if not cfg.train.checkpoint_replay and sessions > 1:
                why += ", again after every resume (train.checkpoint_replay is false)"
            out.append(f"{label} did only {done} of its {configured} configured gradient updates "
                       f"({done / configured:.0%}): {why}; train longer (--episodes) or lower "
                       "agent.learning_starts")
    return out


def _summary(run: RunDir, pack: Pack, train_s: float, compile_s: float | None, sessions: int,
             t_session: float, sharded: bool) -> dict[str, Any]:
    """summary.json: sizes, speeds over all sessions, updates and the last chunk's metrics."""
    cfg = pack.cfg
    agents = len(pack.labels)
    hist = history(run.metrics, agents)
    if not all(hist):
        raise UserError(f"{run.metrics} lost rows of some agents; the summary cannot be written "
                        f"(delete {run.checkpoints} and resume to train again)")
    final = {k: [float(h[k][-1]) for h in hist] for k in hist[0] if k not in ("chunk", "agent")}
    updates_done = [int(np.nansum(h["updates_done"])) for h in hist]
    return {
        "name": cfg.name, "labels": pack.labels, "agents": agents,
        "num_envs": cfg.train.num_envs, "chunks": cfg.total_iterations // cfg.chunk_iterations,
        "iterations": cfg.total_iterations,
        "env_steps_per_agent": int(final["env_steps"][0]),
        "episodes_per_agent": [int(x) for x in final["episodes"]],
        "updates": {"configured_per_agent": cfg.total_iterations * cfg.agent.updates_per_step,
                    "done_per_agent": updates_done},
        "warnings": update_warnings(pack, updates_done, sessions),
        "compile_s": compile_s, "train_s": train_s,
        "env_steps_per_s": (agents * cfg.train.num_envs * cfg.total_iterations / train_s
                            if train_s else None),
        "sessions": sessions, "wall_s_this_session": time.perf_counter() - t_session,
        "device": str(jax.devices()[0].device_kind), "devices": jax.device_count(),
        "processes": distributed.count(),
        "sharded_over_devices": sharded, "final": final,
    }


def cpu_batch_may_hang(agents: int) -> bool:
    """Whether `agents` packed agents risk jaxlib 0.10's CPU LAPACK race here: the trainer steps
    envs in blocks of at most CPU_SAFE_BATCH over all agents (`trainer.env_block`), which more
    agents than that exceed with one env each (docs/training.md)."""
    return cpu_lapack_may_hang() and agents > CPU_SAFE_BATCH


def save_policy(run: RunDir, state: TrainState, pack: Pack) -> None:
    """The final policies (stacked over agents) and what is needed to use them; with several
    processes all call it with the gathered policies and process 0 writes them."""
    import orbax.checkpoint as ocp

    ckpt = ocp.StandardCheckpointer()
    params = distributed.gather(state.agent.shipped_params)
    ckpt.save(run.policy.absolute(), params, force=True)
    ckpt.wait_until_finished()
    masks = distributed.gather(pack.specs.action_mask)
    if not distributed.primary():
        return
    write_json(run.policy_info, {
        "load": f"kamma_jax.policy.load({str(run.root)!r}, agent=i) -> .act(obs) gives the four "
                "wheel torques in N m",
        "labels": pack.labels, "hidden": list(pack.cfg.agent.hidden),
        "action_dims": [int(m.sum()) for m in masks],
        "observation": "v_cmd, omega_cmd, e_v, e_omega, a_v, a_omega",
        "torques": "fl, rl, fr, rr in N m, within [robot.torque_min, robot.torque_max]",
        "checksum": checkpointing.tree_crc32(params)})
