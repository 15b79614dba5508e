"""Crash safety, exact resume, divergence guard and run-directory rules, through the real CLI."""

from __future__ import annotations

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

from tests.conftest import TINY

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def cfg_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("cfg") / "tiny.yaml"
    data = {**TINY, "name": "tiny", "train": {**TINY["train"], "episodes": 40}}
    path.write_text(yaml.safe_dump(data))
    return path


def train_cmd(*args: str) -> list[str]:
    return [sys.executable, "train.py", "--no-progress", *args]


def run(*args: str, timeout: int = 300) -> subprocess.CompletedProcess:
    return subprocess.run(train_cmd(*args), cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout)


def policy(run_dir: Path):
    return ocp.StandardCheckpointer().restore((run_dir / "policy").absolute())


def wait_for_checkpoint(run_dir: Path, proc: subprocess.Popen, step: int = 1) -> None:
    deadline = time.time() + 240
    while not (run_dir / "checkpoints" / str(step)).is_dir():
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else "exited early"
        assert time.time() < deadline, "no checkpoint appeared"
        time.sleep(0.2)


@pytest.fixture(scope="module")
def reference(cfg_file, tmp_path_factory) -> Path:
    run_dir = tmp_path_factory.mktemp("runs") / "reference"
    out = run("--config", str(cfg_file), "--run-dir", str(run_dir))
    assert out.returncode == 0, out.stderr
    return run_dir


def test_sigterm_then_resume_equals_uninterrupted(cfg_file, reference, tmp_path):
    run_dir = tmp_path / "interrupted"
    proc = subprocess.Popen(train_cmd("--config", str(cfg_file), "--run-dir", str(run_dir)),
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for_checkpoint(run_dir, proc)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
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
    from kamma_jax.runner import load_run

    run_dir = tmp_path / "killed"
    proc = subprocess.Popen(train_cmd("--config", str(cfg_file), "--run-dir", str(run_dir)),
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for_checkpoint(run_dir, proc, step=2)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    loaded = load_run(run_dir)
    assert all(np.all(np.isfinite(x)) for x in jax.tree.leaves(loaded.policy_params))


def test_truncated_checkpoint_gives_a_clear_error(reference, tmp_path):
    import shutil

    from kamma_jax.checkpointing import CheckpointError
    from kamma_jax.runner import load_run

    run_dir = tmp_path / "corrupt"
    shutil.copytree(reference, run_dir)
    latest = max(int(p.name) for p in (run_dir / "checkpoints").iterdir() if p.name.isdigit())
    files = sorted((run_dir / "checkpoints" / str(latest) / "state").rglob("*"),
                   key=lambda p: p.stat().st_size if p.is_file() else -1)
    victim = files[-1]
    victim.write_bytes(victim.read_bytes()[: victim.stat().st_size // 2])
    with pytest.raises(CheckpointError, match="incomplete or corrupt"):
        load_run(run_dir)


def test_injected_nan_stops_with_location_and_keeps_last_checkpoint(cfg_file, tmp_path):
    from kamma_jax.runner import load_run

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


def test_existing_run_dir_is_refused_without_resume_or_overwrite(cfg_file, reference):
    out = run("--config", str(cfg_file), "--run-dir", str(reference))
    assert out.returncode == 1 and "already holds a run" in out.stderr


def test_resume_with_another_config_names_the_fields(reference):
    out = run("--resume", str(reference), "--set", "agent.tau=0.5", "--num-envs", "8")
    assert out.returncode == 1
    assert "config differs from the saved run in agent.tau, train.num_envs" in out.stderr


def test_resume_of_a_missing_run_is_a_clear_error(tmp_path):
    out = run("--resume", str(tmp_path / "nothing"))
    assert out.returncode == 2 and "config.yaml does not exist" in out.stderr
