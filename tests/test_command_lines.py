"""Every entry point's user errors: the exact one-line message and exit status 2, through each
command's `main` (one subprocess checks the real process: status, one line, no warp notice)."""

from __future__ import annotations

import io
import subprocess
import sys
import threading
from pathlib import Path
from types import SimpleNamespace

import jax
import pytest
import yaml

import train
from kamma_jax import config as C
from kamma_jax import evaluate, grid, rollout
from kamma_jax.errors import only_main_thread_output, run_command
from tests.conftest import PATIENCE_S, TINY

ROOT = Path(__file__).resolve().parent.parent


def command(main, argv: list[str], capsys) -> tuple[int, str]:
    """A command's exit status and its stderr."""
    try:
        code = run_command(lambda: main(argv))
    except SystemExit as stop:  # argparse
        code = stop.code
    return code, capsys.readouterr().err


@pytest.fixture(scope="module")
def tiny_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("cli") / "tiny.yaml"
    path.write_text(yaml.safe_dump({**TINY, "name": "tiny"}))
    return path


@pytest.fixture(scope="module")
def not_a_run(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("empty")


def bad_yaml(tmp_path: Path) -> str:
    path = tmp_path / "bad.yaml"
    path.write_text("agent:\n  tau: [0.1\n  gamma: 2\n")
    return str(path)


@pytest.mark.parametrize("argv, message", [
    (["--num-envs", "0"], "train.num_envs must be a positive number, got 0"),
    (["--config", "{tmp}/missing.yaml"], "config file {tmp}/missing.yaml does not exist"),
    (["--config", "{bad_yaml}"], "config file {bad_yaml} is not valid YAML: expected ',' or ']', "
     "but got ':' at line 3, column 8"),
    (["--set", "agent.hidden=[64, 64"], "--set 'agent.hidden=[64, 64': the value is not valid "
     "YAML (expected ',' or ']', but got '<stream end>' at line 1, column 8)"),
    (["--set", "agent.taux=1"], "unknown config key 'agent.taux'; allowed: "),
    (["--resume", "{tmp}", "--config", "x.yaml", "--overwrite"],
     "--resume continues {tmp} with its saved config in its own folder; drop --config, "
     "--overwrite"),
    (["--resume", "{tmp}"], "{tmp} is not a run directory (it has no variants.yaml); pass the "
                            "folder train.py wrote, e.g. runs/kamma-gv"),
    (["--config", "{tiny}", "--set", "agent.learning_starts=900"],
     "tiny: no gradient update would ever happen: updates start once agent.learning_starts (900) "
     "transitions are stored, but the run stores only 800 (200 iterations x train.num_envs 4 for "
     "train.episodes 8); raise train.episodes to at least 9 or lower agent.learning_starts"),
    (["--config", "{tiny}", "--run-dir", "{tiny}"], "cannot write the run directory {tiny}: "),
])
def test_train_user_errors(argv, message, tiny_file, tmp_path, capsys):
    fill = {"tmp": tmp_path, "bad_yaml": bad_yaml(tmp_path), "tiny": tiny_file}
    code, err = command(train.main, [a.format(**fill) for a in argv], capsys)
    assert code == 2
    assert err.startswith("error: " + message.format(**fill)) and err.count("\n") == 1, err


def test_train_bad_choice_is_one_line(capsys):
    code, err = command(train.main, ["--algo", "sac"], capsys)
    assert code == 2
    assert err == ("error: argument --algo: invalid choice: 'sac' (choose from 'ddpg', 'ka-ddpg', "
                   "'kamma', 'kamma-il') (see train.py --help)\n")


def test_train_help_explains_the_bar_and_exit_codes(capsys):
    with pytest.raises(SystemExit):
        train.main(["--help"])
    out = capsys.readouterr().out
    assert "`expert p` = the expert weight p_t" in out and "`env steps/s` =" in out
    assert "exit status: 0 done" in out and "130 stopped by Ctrl-C or SIGTERM" in out


@pytest.mark.parametrize("argv, message", [
    (["{tmp}/nothing"], "{tmp}/nothing does not exist; train a run first (python train.py ...)"),
    (["{tmp}"], "{tmp} is not a run directory (it has no variants.yaml)"),
])
def test_evaluate_user_errors(argv, message, tmp_path, capsys):
    code, err = command(evaluate.main, [a.format(tmp=tmp_path) for a in argv], capsys)
    assert code == 2 and err.startswith("error: " + message.format(tmp=tmp_path))
    assert err.count("\n") == 1


def test_evaluate_process_prints_one_line_and_no_warp_notice(not_a_run):
    out = subprocess.run([sys.executable, "-m", "kamma_jax.evaluate", str(not_a_run)], cwd=ROOT,
                         capture_output=True, text=True, timeout=PATIENCE_S)
    assert out.returncode == 2 and out.stdout == ""
    assert out.stderr == (f"error: {not_a_run} is not a run directory (it has no variants.yaml); "
                          "pass the folder train.py wrote, e.g. runs/kamma-gv\n")


@pytest.mark.parametrize("argv, message", [
    (["nope", "--out", "{tmp}/o"], "grid 'nope': no file "),
    (["{bad_yaml}", "--out", "{tmp}/o"],
     "grid {bad_yaml} is not valid YAML: expected ',' or ']', but got ':' at line 3, column 8"),
    (["tiny", "--out", "{tmp}/o", "--variants", "sac"],
     "--variants: unknown ['sac']; the grid has kamma, kamma-il"),
    (["tiny", "--out", "{tmp}/o", "--seeds", "0"], "--seeds must be positive, got 0"),
    (["tiny", "--out", "{tmp}/o", "--max-agents", "0"], "--max-agents must be positive, got 0"),
    (["tiny", "--out", "{bad_yaml}"], "--out {bad_yaml} is a file; pass a folder"),
    (["tiny", "--out", "{tmp}/o", "--set", "agent.tau=2"], "agent.tau and agent.gamma must lie"),
])
def test_grid_user_errors(argv, message, tmp_path, capsys):
    fill = {"tmp": tmp_path, "bad_yaml": bad_yaml(tmp_path)}
    code, err = command(grid.main, [a.format(**fill) for a in argv], capsys)
    assert code == 2
    assert err.startswith("error: " + message.format(**fill)) and err.count("\n") == 1, err


@pytest.mark.parametrize("argv, message", [
    (["{tmp}", "--out", "x.xyz"], "--out x.xyz: unknown figure format '.xyz'; use one of "),
    (["{tmp}", "--video", "x.avi"], "--video x.avi: the video is written as MP4; name it *.mp4"),
    (["{tmp}"], "{tmp} is not a run directory (it has no variants.yaml)"),
])
def test_rollout_user_errors(argv, message, tmp_path, capsys):
    code, err = command(rollout.main, [a.format(tmp=tmp_path) for a in argv], capsys)
    assert code == 2
    assert err.startswith("error: " + message.format(tmp=tmp_path)) and err.count("\n") == 1, err


def test_low_update_runs_are_flagged_in_the_summary(tmp_path):
    from kamma_jax import runner
    from kamma_jax.rundir import RunDir

    cfg = C.from_dict({**TINY, "agent": {**TINY["agent"], "learning_starts": 600}})
    pack = SimpleNamespace(cfg=cfg, labels=["tiny/seed20"])
    # 200 iterations x 2 updates configured; as logged, updates began at iteration 150 of 200.
    rows = ["chunk,agent,label,env_steps,episodes,updates_done"] + [
        f"{c},0,tiny/seed20,{100 * c},{c},{0 if c <= 6 else 50}" for c in range(1, 9)]
    (tmp_path / "metrics.csv").write_text("\n".join(rows) + "\n")
    summary = runner._summary(RunDir(tmp_path), pack, train_s=2.0, compile_s=1.0, sessions=1,
                              t_session=0.0, sharded=False)
    assert summary["updates"] == {"configured_per_agent": 400, "done_per_agent": [100]}
    assert summary["warnings"] == [
        "tiny/seed20 did only 100 of its 400 configured gradient updates (25%): updates wait for "
        "agent.learning_starts 600 stored transitions, 150 of the 200 iterations; train longer "
        "(--episodes) or lower agent.learning_starts"]
    line = train.done_line(tmp_path, summary)
    assert line.endswith("1 warning(s) in summary.json: " + summary["warnings"][0])


def test_background_threads_are_muted_around_checkpoint_reads(monkeypatch):
    """Other threads' writes are dropped inside the block and, after a failure, for good; the
    main thread's error still gets through."""
    err = io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)

    def from_a_thread(text: str) -> None:
        worker = threading.Thread(target=lambda: sys.stderr.write(text))
        worker.start()
        worker.join()

    with only_main_thread_output():
        from_a_thread("Traceback (noise during a read)\n")
        sys.stderr.write("main 1\n")
    from_a_thread("thread after a good read\n")
    with pytest.raises(OSError), only_main_thread_output():
        raise OSError("corrupt")
    from_a_thread("Traceback (noise after a failed read)\n")
    sys.stderr.write("error: corrupt\n")
    assert err.getvalue() == "main 1\nthread after a good read\nerror: corrupt\n"


def test_a_cpu_batch_that_may_hang_is_warned_of(monkeypatch):
    """jaxlib 0.10's CPU LAPACK race: the trainer steps at most 512 envs per batch over all
    agents (trainer.env_block), which only more than 512 agents exceed; jaxlib 0.11 runs the
    batch inline (docs/training.md)."""
    from kamma_jax.runner import cpu_batch_may_hang

    monkeypatch.setattr(jax, "default_backend", lambda: "cpu")
    monkeypatch.setattr(jax, "__version_info__", (0, 10, 2))
    assert cpu_batch_may_hang(513) and not cpu_batch_may_hang(512)
    monkeypatch.setattr(jax, "__version_info__", (0, 11, 2))
    assert not cpu_batch_may_hang(1024)
    monkeypatch.setattr(jax, "__version_info__", (0, 10, 2))
    monkeypatch.setattr(jax, "default_backend", lambda: "gpu")
    assert not cpu_batch_may_hang(23040)
