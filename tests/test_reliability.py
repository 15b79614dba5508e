"""Crash safety, exact resume, divergence guard and run-directory rules, through the real CLI."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import jax
import numpy as np
import orbax.checkpoint as ocp
import pytest
import yaml

from tests.conftest import PATIENCE_S, TINY

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def cfg_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("cfg") / "tiny.yaml"
    data = {**TINY, "name": "tiny", "train": {**TINY["train"], "episodes": 16}}
    path.write_text(yaml.safe_dump(data))
    return path


def train_cmd(*args: str) -> list[str]:
    return [sys.executable, "train.py", "--no-progress", *args]


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(train_cmd(*args), cwd=ROOT, capture_output=True, text=True,
                          timeout=PATIENCE_S)


def policy(run_dir: Path):
    return ocp.StandardCheckpointer().restore((run_dir / "policy").absolute())


def wait_for_checkpoint(run_dir: Path, proc: subprocess.Popen, step: int = 1) -> None:
    deadline = time.time() + PATIENCE_S
    while not (run_dir / "checkpoints" / str(step)).is_dir():
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else "exited early"
        assert time.time() < deadline, "no checkpoint appeared"
        time.sleep(0.2)


def finished_run(cfg: Path, run_dir: Path) -> Path:
    """Train `cfg` uninterrupted into `run_dir`."""
    out = run("--config", str(cfg), "--run-dir", str(run_dir))
    assert out.returncode == 0, out.stderr
    return run_dir


@pytest.fixture(scope="module")
def reference(cfg_file, tmp_path_factory) -> Path:
    return finished_run(cfg_file, tmp_path_factory.mktemp("runs") / "reference")


@pytest.fixture(scope="module")
def short_cfg(cfg_file, tmp_path_factory) -> Path:
    """cfg_file for 8 episodes: the same compiled program (chunks do not depend on the horizon)."""
    path = tmp_path_factory.mktemp("cfg") / "short.yaml"
    data = yaml.safe_load(cfg_file.read_text())
    path.write_text(yaml.safe_dump({**data, "train": {**data["train"], "episodes": 8}}))
    return path


@pytest.fixture(scope="module")
def short_reference(short_cfg, tmp_path_factory) -> Path:
    return finished_run(short_cfg, tmp_path_factory.mktemp("runs") / "short")


def test_sigterm_then_resume_equals_uninterrupted(cfg_file, reference, tmp_path):
    run_dir = tmp_path / "interrupted"
    proc = subprocess.Popen(train_cmd("--config", str(cfg_file), "--run-dir", str(run_dir)),
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for_checkpoint(run_dir, proc)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=PATIENCE_S)
    assert proc.returncode == 130, err
    assert "Resume with: python train.py --resume" in err
    assert not (run_dir / "policy").exists()  # it really stopped early
    out = run("--resume", str(run_dir))
    assert out.returncode == 0, out.stderr
    for a, b in zip(jax.tree.leaves(policy(run_dir)), jax.tree.leaves(policy(reference)), strict=True):
        np.testing.assert_array_equal(a, b)
    rows = (run_dir / "metrics.csv").read_text().splitlines()
    ref_rows = (reference / "metrics.csv").read_text().splitlines()
    assert len(rows) == len(ref_rows)  # no chunk logged twice or lost


def test_kill_9_leaves_a_loadable_checkpoint(cfg_file, tmp_path):
    from kamma_jax.packs import load_run

    run_dir = tmp_path / "killed"
    proc = subprocess.Popen(train_cmd("--config", str(cfg_file), "--run-dir", str(run_dir)),
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for_checkpoint(run_dir, proc, step=2)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    loaded = load_run(run_dir)
    assert all(np.all(np.isfinite(x)) for x in jax.tree.leaves(loaded.policy_params))


def test_truncated_checkpoint_gives_a_clear_error(reference, tmp_path):
    from kamma_jax.checkpointing import CheckpointError
    from kamma_jax.packs import load_run

    run_dir = tmp_path / "corrupt"
    shutil.copytree(reference, run_dir)
    latest = max(int(p.name) for p in (run_dir / "checkpoints").iterdir() if p.name.isdigit())
    files = sorted((run_dir / "checkpoints" / str(latest) / "state").rglob("*"),
                   key=lambda p: p.stat().st_size if p.is_file() else -1)
    victim = files[-1]
    victim.write_bytes(victim.read_bytes()[: victim.stat().st_size // 2])
    with pytest.raises(CheckpointError, match="incomplete, corrupt or from another kamma_jax version"):
        load_run(run_dir)


def test_injected_nan_stops_with_location_and_keeps_last_checkpoint(cfg_file, tmp_path):
    from kamma_jax.packs import load_run

    run_dir = tmp_path / "nan"
    # Updates start after chunk 2 is checkpointed; a 1e30 learning rate then overflows.
    out = run("--config", str(cfg_file), "--run-dir", str(run_dir), "--set",
              "agent.critic_lr=1e30", "--set", "agent.actor_lr=1e30", "--set",
              "agent.learning_starts=200")
    assert out.returncode == 1
    assert "training diverged: non-finite" in out.stderr
    assert "at iteration" in out.stderr and "tiny/seed20" in out.stderr
    assert "last good checkpoint" in out.stderr
    loaded = load_run(run_dir)
    assert all(np.all(np.isfinite(x)) for x in jax.tree.leaves(loaded.policy_params))


def test_a_run_saves_and_loads_the_shipped_actor(tiny_mixed_run):
    """policy/ and load_run hold the averaged actor where a variant averages (d4) and the last
    actor where it does not (d1), as the final checkpoint's state has them."""
    from kamma_jax import checkpointing
    from kamma_jax.packs import build_pack, last_actors, load_run, restore_policy
    from kamma_jax.rundir import RunDir, read_variants

    run = RunDir(tiny_mixed_run)
    pack = build_pack(read_variants(run))
    mngr = checkpointing.manager(run.checkpoints, 1)
    state = checkpointing.restore(mngr, mngr.latest_step(), pack.trainer.init(pack.specs))
    leaf = lambda tree, i: np.asarray(jax.tree.leaves(tree)[0])[i]  # noqa: E731
    for saved in (restore_policy(run, pack).actor, load_run(run.root).policy_params.actor):
        np.testing.assert_array_equal(leaf(saved, 0), leaf(state.agent.average_actor, 0))
        np.testing.assert_array_equal(leaf(saved, 1), leaf(state.agent.actor, 1))
    assert np.abs(leaf(state.agent.average_actor, 0) - leaf(state.agent.actor, 0)).max() > 1e-6
    # The evaluation rolls out the online actors beside the shipped ones only where some
    # packed agent averages (the tiny grid's eval.json has them: tests/test_evaluate_grid.py).
    np.testing.assert_array_equal(leaf(last_actors(pack, state).actor, 0),
                                  leaf(state.agent.actor, 0))
    off = [dataclasses.replace(v, cfg=dataclasses.replace(v.cfg, agent=dataclasses.replace(
        v.cfg.agent, policy_average_steps=0))) for v in pack.variants]
    none_average = dataclasses.replace(pack, variants=off)
    assert last_actors(none_average, state) is None


def test_existing_run_dir_is_refused_without_resume_or_overwrite(cfg_file, reference):
    out = run("--config", str(cfg_file), "--run-dir", str(reference))
    assert out.returncode == 2
    assert out.stderr == (f"error: {reference} already holds a run; pass --resume {reference} to "
                          "continue it or --overwrite to replace it\n")


def test_resume_with_another_config_names_the_fields(reference):
    out = run("--resume", str(reference), "--set", "agent.tau=0.5", "--num-envs", "8")
    assert out.returncode == 2
    assert out.stderr == (f"error: resume {reference}: config differs from the saved run in "
                          "agent.tau, train.num_envs; only train.episodes (a longer run) may "
                          "change; use another run directory or --overwrite to change anything "
                          "else\n")


def test_resume_of_a_missing_run_is_a_clear_error(tmp_path):
    out = run("--resume", str(tmp_path / "nothing"))
    assert out.returncode == 2
    assert out.stderr == (f"error: {tmp_path / 'nothing'} does not exist; train a run first "
                          "(python train.py ...)\n")


TIMING = ("wall_s", "env_steps_per_s")


def metrics(run_dir: Path) -> list[dict[str, str]]:
    """metrics.csv rows without the wall-clock columns (which differ between any two runs)."""
    from kamma_jax.run_logging import read_rows

    return [{k: v for k, v in r.items() if k not in TIMING} for r in read_rows(run_dir / "metrics.csv")]


def assert_same_policy(a: Path, b: Path) -> None:
    for x, y in zip(jax.tree.leaves(policy(a)), jax.tree.leaves(policy(b)), strict=True):
        np.testing.assert_array_equal(x, y)


def snapshot(root: Path) -> dict[str, tuple[bytes, int]]:
    """Every file's bytes and modification time."""
    return {str(p.relative_to(root)): (p.read_bytes(), p.stat().st_mtime_ns)
            for p in sorted(root.rglob("*")) if p.is_file()}


def test_resume_of_a_finished_run_changes_nothing(short_reference):
    before = snapshot(short_reference)
    out = run("--resume", str(short_reference))
    assert out.returncode == 0, out.stderr
    assert out.stderr == (f"{short_reference} is complete (8 chunks, 8 episodes per agent): "
                          "nothing to do. To train longer, add --episodes N with N > 8\n")
    assert out.stdout.startswith(f"done: {short_reference} — ")
    assert snapshot(short_reference) == before


def test_sigterm_while_compiling_then_resume_equals_uninterrupted(short_cfg, short_reference,
                                                                  tmp_path):
    run_dir = tmp_path / "early"
    err_path = tmp_path / "stderr.txt"
    with err_path.open("w") as err:
        # Without the shared compilation cache, so compiling takes seconds and the signal surely
        # lands in it (a cache hit once let this short run finish first).
        env = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
        proc = subprocess.Popen(train_cmd("--config", str(short_cfg), "--run-dir", str(run_dir)),
                                cwd=ROOT, stdout=subprocess.DEVNULL, stderr=err, text=True,
                                env=env)
        deadline = time.time() + PATIENCE_S
        while "compiling" not in err_path.read_text():
            assert proc.poll() is None and time.time() < deadline, err_path.read_text()
            time.sleep(0.05)
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=PATIENCE_S)
    assert proc.returncode == 130
    assert err_path.read_text().splitlines()[-1] == (
        "stopped (SIGTERM) while compiling; the run continues from the start (no chunk was "
        f"saved). Resume with: python train.py --resume {run_dir}")
    assert not any((run_dir / "checkpoints").iterdir())
    out = run("--resume", str(run_dir))
    assert out.returncode == 0, out.stderr
    assert_same_policy(run_dir, short_reference)
    assert metrics(run_dir) == metrics(short_reference)


def test_resume_with_more_episodes_continues_exactly(short_reference, reference, tmp_path):
    run_dir = tmp_path / "longer"
    shutil.copytree(short_reference, run_dir)
    out = run("--resume", str(run_dir), "--episodes", "12")
    assert out.returncode == 0 and "continuing after chunk 8" in out.stderr, out.stderr
    # Nothing depends on the horizon: 8 episodes continued to 12 are the 16-episode run's first 12.
    assert metrics(run_dir) == metrics(reference)[:12]
    summary = json.loads((run_dir / "summary.json").read_text())
    assert (summary["iterations"], summary["sessions"]) == (12 * 100 // 4, 2)
    assert yaml.safe_load((run_dir / "config.yaml").read_text())["train"]["episodes"] == 12
    out = run("--resume", str(run_dir), "--episodes", "10")
    assert out.returncode == 2
    assert out.stderr == (f"error: resume {run_dir}: train.episodes 10 is shorter than the saved "
                          "run's 12\n")


def test_corrupt_checkpoint_is_one_line_and_deleting_it_falls_back(short_reference, tmp_path):
    run_dir = tmp_path / "corrupt-cli"
    shutil.copytree(short_reference, run_dir)
    (run_dir / "summary.json").unlink()  # as if stopped after the last checkpoint
    # Every array data file cut in half: which one a restore reads first depends on the file
    # system's order, so cutting one file only (the largest) did not always break the restore.
    for data in (run_dir / "checkpoints" / "8" / "state").rglob("d/*"):
        data.write_bytes(data.read_bytes()[: data.stat().st_size // 2])
    out = run("--resume", str(run_dir))
    assert out.returncode == 2 and "Traceback" not in out.stderr
    last = out.stderr.splitlines()[-1]
    assert last.startswith(f"error: checkpoint 8 in {run_dir}/checkpoints is incomplete, corrupt or "
                           "from another kamma_jax version (")
    assert last.endswith("); delete that step's folder to fall back to an earlier one")
    assert out.stderr.count("\n") == 2  # the run's one start-up line, then the error
    shutil.rmtree(run_dir / "checkpoints" / "8")
    out = run("--resume", str(run_dir))
    assert out.returncode == 0 and "continuing after chunk 7" in out.stderr, out.stderr
    assert_same_policy(run_dir, short_reference)


def test_a_failed_checkpoint_write_is_a_clear_error(tiny_cfg, tiny_trainer, tmp_path, monkeypatch):
    from kamma_jax import checkpointing
    from kamma_jax.trainer import AgentSpec, stack_specs

    state = tiny_trainer.init(stack_specs([AgentSpec.from_config(tiny_cfg, 0)]))
    mngr = checkpointing.manager(tmp_path / "checkpoints", 2)

    def disk_full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(mngr, "save", disk_full)
    with pytest.raises(checkpointing.CheckpointError) as err:
        checkpointing.save(mngr, 3, state, {}, with_replay=True)
    assert str(err.value) == (f"writing checkpoint 3 to {tmp_path / 'checkpoints'} failed "
                              "(OSError: [Errno 28] No space left on device)")


def flip_each_data_file(saved: Path, tmp_path: Path, restore, want: list, error: type,
                        under: str = ".") -> int:
    """Flip the middle byte of each orbax data file in `saved`/`under`, one at a time in a copy of
    `saved`; each `restore(copy)` must raise `error` or give exactly `want` (the leaves).
    Returns the number refused."""
    refused = 0
    for rel in sorted(p.relative_to(saved) for p in (saved / under).rglob("d/*")):
        copy = tmp_path / "copy"
        shutil.rmtree(copy, ignore_errors=True)
        shutil.copytree(saved, copy)
        data = bytearray((copy / rel).read_bytes())
        data[len(data) // 2] ^= 0xFF
        (copy / rel).write_bytes(bytes(data))
        try:
            got = restore(copy)
        except error:
            refused += 1
            continue
        for a, b in zip(want, jax.tree.leaves(got), strict=True):
            np.testing.assert_array_equal(a, np.asarray(b), err_msg=f"flipped byte in {rel}")
    return refused


# A refused restore leaves orbax's read tasks to finish on a closed event loop (harmless).
@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_a_flipped_byte_in_any_checkpoint_file_never_restores_other_values(tiny_cfg, tiny_trainer,
                                                                          tmp_path):
    """orbax's zstd chunks carry no checksum: without the CRC-32 in the metadata, a flipped byte
    in 4 of 6 read data files restored silently different weights (measured 2026-12-20)."""
    from kamma_jax import checkpointing
    from kamma_jax.trainer import AgentSpec, stack_specs

    state = tiny_trainer.init(stack_specs([AgentSpec.from_config(tiny_cfg, 0)]))
    saved = tmp_path / "saved"
    checkpointing.save(checkpointing.manager(saved, 1), 1, state, {}, with_replay=True)
    want = [np.asarray(x) for x in jax.tree.leaves(jax.device_get(state))]
    refused = flip_each_data_file(saved, tmp_path, lambda d: checkpointing.restore(
        checkpointing.manager(d, 1), 1, state), want, checkpointing.CheckpointError)
    assert refused >= 2  # the state's and the replay's data were read


def test_a_checkpoint_restores_with_its_metadata_and_refuses_without_it(tiny_cfg, tiny_trainer,
                                                                        tmp_path):
    """A resume reads the step's folder once: the arrays and the metadata written beside them;
    without meta/ it stops with the one-line checkpoint error, not a KeyError later."""
    from kamma_jax import checkpointing
    from kamma_jax.trainer import AgentSpec, stack_specs

    state = tiny_trainer.init(stack_specs([AgentSpec.from_config(tiny_cfg, 0)]))
    mngr = checkpointing.manager(tmp_path / "saved", 1)
    checkpointing.save(mngr, 1, state, {"train_s": 12.5, "sessions": 3}, with_replay=False)
    _, meta = checkpointing.restore_with_meta(mngr, 1, state)
    assert (meta["train_s"], meta["sessions"]) == (12.5, 3)
    shutil.rmtree(tmp_path / "saved" / "1" / "meta")
    with pytest.raises(checkpointing.CheckpointError, match=r"checkpoint 1 in .*KeyError.*meta"):
        checkpointing.restore_with_meta(checkpointing.manager(tmp_path / "saved", 1), 1, state)


# A refused restore leaves orbax's read tasks to finish on a closed event loop (harmless).
@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_a_flipped_byte_in_the_saved_policy_is_refused(tiny_mixed_run, tmp_path):
    """The shipped weights (what a robot loads) carry their own CRC-32 in policy.json."""
    from kamma_jax.errors import UserError
    from kamma_jax.policy import load_all

    want = [np.asarray(x) for p in load_all(tiny_mixed_run) for x in jax.tree.leaves(p.params)]
    refused = flip_each_data_file(tiny_mixed_run, tmp_path, lambda d: [
        p.params for p in load_all(d)], want, UserError, under="policy")
    assert refused >= 1


@pytest.mark.parametrize("damage", ["cut", "list"])
def test_a_damaged_policy_description_is_a_one_line_error(tiny_mixed_run, tmp_path, damage):
    """policy.json holds the weights' checksum: unreadable, it must not skip the check or end in
    a JSON traceback."""
    from kamma_jax.errors import UserError
    from kamma_jax.policy import load_all

    run = tmp_path / "run"
    shutil.copytree(tiny_mixed_run, run)
    info = run / "policy.json"
    text = info.read_text()
    info.write_text(text[: len(text) // 2] if damage == "cut" else "[]")
    with pytest.raises(UserError, match=r"policy\.json is unreadable.*delete it"):
        load_all(run)


def test_a_pruned_run_with_a_damaged_summary_is_a_one_line_error(tiny_mixed_run, tmp_path):
    """Without checkpoints (a results directory), summary.json alone counts the iterations."""
    from kamma_jax.errors import UserError
    from kamma_jax.packs import load_run

    run = tmp_path / "run"
    shutil.copytree(tiny_mixed_run, run, ignore=shutil.ignore_patterns("checkpoints"))
    assert load_run(run).iterations > 0
    (run / "summary.json").write_text("{")
    with pytest.raises(UserError, match=r"summary\.json is unreadable.*no checkpoint"):
        load_run(run)


def test_a_pruned_run_without_a_summary_counts_its_iterations_from_the_metrics(tiny_mixed_run,
                                                                               tmp_path):
    """A device call cut off after the policies were written leaves no summary.json: the last
    logged chunk counts the iterations (8 episodes x 10 steps over 4 envs = 20, one chunk)."""
    from kamma_jax.errors import UserError
    from kamma_jax.packs import load_run

    run = tmp_path / "run"
    shutil.copytree(tiny_mixed_run, run, ignore=shutil.ignore_patterns("checkpoints", "summary.json"))
    assert load_run(run).iterations == 20
    header = (run / "metrics.csv").read_text().splitlines()[0]
    (run / "metrics.csv").write_text(header + "\n")
    with pytest.raises(UserError, match=r"neither summary\.json nor a logged chunk"):
        load_run(run)


def test_a_stop_swallowed_by_an_ignoring_callback_stops_at_the_next_phase():
    """The handler raises wherever the main thread is; inside JAX's garbage-collection hook
    (during compilation) that exception is printed and dropped. The next phase change stops."""
    from kamma_jax.runner import StopFlag

    with StopFlag() as stop:
        stop.phase = "while compiling"
        try:  # what "Exception ignored in: <function _xla_gc_callback ...>" does
            stop._handle(signal.SIGTERM, None)
        except KeyboardInterrupt:
            pass
        with pytest.raises(KeyboardInterrupt, match="SIGTERM"):
            stop.phase = "while training"
        assert stop.phase == "while compiling"  # the stop message names where it landed
    # A signal noted in the training loop stops after its chunk; once the loop has ended (the
    # last chunk), the run goes on to save and evaluate as before.
    with StopFlag() as stop:
        stop.deferring = True
        stop._handle(signal.SIGINT, None)
        stop.deferring = False
        stop.phase = "while saving the policies"
        assert stop.signum == signal.SIGINT
