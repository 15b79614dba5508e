"""train.py as two local processes under jax.distributed (kamma_jax.launch, CPU, gloo): the same
agents as one process, a stop by SIGTERM that resumes exactly, uneven agents refused."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import orbax.checkpoint as ocp
import pytest
import yaml

from kamma_jax.trainer import AgentSpec, stack_specs
from tests.conftest import PATIENCE_S, TINY
from tests.test_reliability import assert_same_policy, metrics, wait_for_checkpoint

ROOT = Path(__file__).resolve().parent.parent
TWO = {**TINY, "name": "tiny", "train": {**TINY["train"], "num_seeds": 2, "episodes": 4}}
"""Two agents (seeds 20, 21), 4 chunks of 25 iterations, a checkpoint after every chunk."""


def launch(*args: str) -> list[str]:
    return [sys.executable, "-m", "kamma_jax.launch", "--processes", "2", "--", "train.py",
            "--no-progress", *args]


def config(tmp: Path, name: str, **train: object) -> Path:
    path = tmp / f"{name}.yaml"
    path.write_text(yaml.safe_dump({**TWO, "train": {**TWO["train"], **train}}))
    return path


@pytest.fixture(scope="module")
def two_process_run(tmp_path_factory) -> Path:
    """TWO trained by two processes, one agent each (no ramp evaluation: the grid test below
    evaluates across processes)."""
    tmp = tmp_path_factory.mktemp("dist")
    out = subprocess.run(launch("--config", str(config(tmp, "run")), "--run-dir", str(tmp / "run")),
                         cwd=ROOT, capture_output=True, text=True, timeout=PATIENCE_S)
    assert out.returncode == 0, out.stderr
    done = [line for line in out.stdout.splitlines() if line.startswith("done: ")]
    assert len(done) == 1 and done[0].startswith(f"done: {tmp / 'run'} — ")  # by process 0
    return tmp / "run"


def test_two_processes_give_the_one_process_agents(two_process_run, tiny_trainer, tiny_cfg):
    summary = json.loads((two_process_run / "summary.json").read_text())
    assert (summary["processes"], summary["devices"], summary["sharded_over_devices"]) == (2, 2, True)
    assert summary["labels"] == ["tiny/seed20", "tiny/seed21"]
    assert [r["agent"] for r in metrics(two_process_run)] == ["0", "1"] * 4  # one log, both agents

    specs = stack_specs([AgentSpec.from_config(tiny_cfg, s) for s in (20, 21)])
    state = tiny_trainer.init(specs)
    for _ in range(4):
        state, _ = tiny_trainer.run_chunk(state, specs, 25)
    # Each agent's noise-free actions on the states it visited (its last 64 stored observations).
    stored = int(state.replay.count[0])
    obs = state.replay.data.obs[:, stored - 64:stored]
    theirs = ocp.StandardCheckpointer().restore((two_process_run / "policy").absolute(),
                                                state.agent.shipped_params)
    act = jax.jit(jax.vmap(tiny_trainer.deterministic_action))
    one = np.asarray(act(state.agent.shipped_params, specs, obs))
    two = np.asarray(act(theirs, specs, obs))
    # Not bit for bit: each process's CPU device has its own thread pool, so float sums are
    # ordered differently (as with two devices of one process, tests/test_sharding.py), and the
    # yaw rate's ~1e-7 rad/s of noise steers the yaw-input weights differently over 100 updates
    # (measured: mean |difference| 6e-4, largest 0.023 of the [-1, 1] action).
    assert np.abs(two - one).mean() < 5e-3 and np.abs(two - one).max() < 0.1
    assert np.abs(one[0] - one[1]).mean() > 0.1  # two different agents (measured: 0.25 apart)


def test_sigterm_stops_both_processes_and_resume_continues_exactly(two_process_run, tmp_path):
    run_dir = tmp_path / "stopped"
    proc = subprocess.Popen(launch("--config", str(config(tmp_path, "stop")),
                                   "--run-dir", str(run_dir)),
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for_checkpoint(run_dir, proc)
    proc.send_signal(signal.SIGTERM)  # to the launcher, which forwards it to both processes
    _, err = proc.communicate(timeout=PATIENCE_S)
    assert proc.returncode == 130, err
    assert (f"checkpoint written. Resume with: python train.py --resume {run_dir} (with 2 "
            "processes)") in err
    assert not (run_dir / "policy").exists()
    out = subprocess.run(launch("--resume", str(run_dir)), cwd=ROOT, capture_output=True,
                         text=True, timeout=PATIENCE_S)
    assert out.returncode == 0, out.stderr
    # The same two processes, the same programs: the stopped and resumed run ends bit-identical.
    assert_same_policy(run_dir, two_process_run)
    assert metrics(run_dir) == metrics(two_process_run)


def test_agents_that_do_not_split_over_the_processes_are_refused(tmp_path):
    out = subprocess.run(launch("--config", str(config(tmp_path, "three", num_seeds=3)),
                                "--run-dir", str(tmp_path / "run")),
                         cwd=ROOT, capture_output=True, text=True, timeout=PATIENCE_S)
    assert out.returncode == 2
    assert ("error: 3 agents do not split evenly over the 2 devices of 2 processes; train a "
            "multiple of 2 agents (e.g. --seeds) or start fewer processes\n") in out.stderr
    assert not (tmp_path / "run").exists()


def test_launcher_flags_go_together(capsys, monkeypatch):
    import train
    from tests.test_command_lines import command

    for var in ("JAX_COORDINATOR_ADDRESS", "JAX_NUM_PROCESSES", "JAX_PROCESS_ID",
                "SLURM_STEP_NODELIST"):
        monkeypatch.delenv(var, raising=False)
    assert command(train.main, ["--coordinator", "localhost:1234", "--num-processes", "2"],
                   capsys) == (2, "error: several processes need --coordinator, --num-processes "
                               "and --process-id (or their environment variables); missing "
                               "--process-id (JAX_PROCESS_ID)\n")
    assert command(train.main, ["--coordinator", "localhost:1234", "--num-processes", "2",
                                "--process-id", "2"], capsys) == (
        2, "error: --process-id must be in 0..1 for --num-processes 2, got 2\n")


def test_the_tiny_grid_as_two_processes_gives_the_one_process_results(tiny_grid, tmp_path):
    """Each process trains one of the tiny grid's two agents (its one pack of kamma + kamma-il)."""
    out = tmp_path / "grid"
    res = subprocess.run([sys.executable, "-m", "kamma_jax.launch", "--processes", "2", "--",
                          "-m", "kamma_jax.grid", "tiny", "--out", str(out), "--no-progress"],
                         cwd=ROOT, capture_output=True, text=True, timeout=PATIENCE_S)
    assert res.returncode == 0, res.stderr[-3000:]
    one = json.loads((tiny_grid / "results.json").read_text())
    two = json.loads((out / "results.json").read_text())
    assert set(two) == set(one) and set(two["variants"]) == {"kamma", "kamma-il"}
    for name in ("kamma", "kamma-il"):
        assert set(two["variants"][name]) == set(one["variants"][name])
        # within 1 %, not bit for bit: see test_two_processes_give_the_one_process_agents
        np.testing.assert_allclose(np.mean(two["variants"][name]["tracking_error"]),
                                   np.mean(one["variants"][name]["tracking_error"]), rtol=1e-2)
