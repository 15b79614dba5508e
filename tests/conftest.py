"""Shared, compiled-once fixtures: the env and its jitted functions, a tiny trainer, a tiny grid.

Every test process (this one and the train.py / grid subprocesses, which inherit the
environment) shares one persistent XLA compilation cache, so a program compiled once in the
session is read back instead of compiled again: the same executable, so results are unchanged.
"""

from __future__ import annotations

import atexit
import dataclasses
import fcntl
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

_CACHE = tempfile.mkdtemp(prefix="kamma-jax-test-xla-cache-")
atexit.register(shutil.rmtree, _CACHE, ignore_errors=True)
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", _CACHE)
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES", "-1")
# LLVM at -O0: CPU compiles 10-17 % quicker for slower code, which the tiny runs do not feel
# (tests/test_env.py 191 s against 213 s, tests/test_trainer.py 579 s against 693 s, 2026-12-22);
# tests/test_learning_probe.py, which trains 2000 iterations, compiles its chunk at level 3.
os.environ["XLA_FLAGS"] = " ".join(
    filter(None, (os.environ.get("XLA_FLAGS"), "--xla_backend_optimization_level=0")))

import jax  # noqa: E402  (after the cache settings, which JAX reads at import)
import pytest  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
PATIENCE_S = 1800
"""Hang guard for a subprocess or a wait in a test, not a speed check: CI's 2-core machine ran
the suite 2.1x slower than the development machine (4592 s against 2188 s, 2026-12-21), and
two waits of 120 and 240 s ran out there."""
sys.path.insert(0, str(ROOT))

from kamma_jax import config as C  # noqa: E402
from kamma_jax.envs import Randomization, RobotParams, SkidSteerEnv, TaskParams  # noqa: E402

TINY = {
    # 200 Hz physics (20 substeps, not 60): a third of the CPU step, and the Controller's ramp
    # errors equal the 600 Hz ones to 1e-4 m/s (measured 2026-12-22); these runs test mechanics.
    "robot": {"physics_hz": 200},
    # Normalised observations alone: with the fine inputs (the default), which scale the yaw
    # rate's float noise by 10, runs whose sums are ordered differently (two devices, two
    # processes) drifted past the placement tests' tolerances (mean action difference 0.008
    # against 0.005, 2026-12-18); `tiny_fine_run` and the tiny grid have them.
    "agent": {"hidden": [32, 32], "batch_size": 64, "replay_capacity": 4000,
              "learning_starts": 64, "updates_per_step": 2, "fine_inputs": 0.0},
    "train": {"num_envs": 4, "episodes": 8, "num_seeds": 1, "chunk_iterations": 25,
              "checkpoint_every": 1, "evaluate": False},
}


@pytest.fixture(scope="session")
def env() -> SkidSteerEnv:
    return SkidSteerEnv(RobotParams(), TaskParams(action_dim=4))


@pytest.fixture(scope="session")
def env_step(env):
    return jax.jit(env.step)


@pytest.fixture(scope="session")
def env_reset_to(env):
    return jax.jit(env.reset_to)


@pytest.fixture(scope="session")
def dr_env() -> SkidSteerEnv:
    """The default robot with domain randomisation on (default ranges)."""
    return SkidSteerEnv(RobotParams(), TaskParams(action_dim=4), Randomization(enabled=True))


@pytest.fixture(scope="session")
def dr_step(dr_env):
    """Jitted, vmapped step of `dr_env`: one compile serves every batch of the same size."""
    return jax.jit(jax.vmap(dr_env.step))


@pytest.fixture(scope="session")
def tiny_cfg() -> C.ExperimentConfig:
    return C.from_dict(TINY)


@pytest.fixture(scope="session")
def tiny_trainer(tiny_cfg):
    from kamma_jax.packs import make_env
    from kamma_jax.trainer import Trainer

    return Trainer(make_env(tiny_cfg), tiny_cfg)


def with_algo(cfg: C.ExperimentConfig, algo: str) -> C.ExperimentConfig:
    return dataclasses.replace(cfg, agent=dataclasses.replace(cfg.agent, algo=algo))


@pytest.fixture(scope="session")
def tiny_mixed_run(tmp_path_factory) -> Path:
    """A finished tiny run of a 4D and a 1D learner (one seed each, one compiled program) with
    10-step episodes, so that evaluating it is quick; the 4D learner ships its averaged actor
    (`agent.policy_average_steps`), the 1D one its last."""
    from kamma_jax import runner
    from kamma_jax.rundir import Variant

    cfg = C.from_dict({**TINY, "robot": {**TINY["robot"], "episode_steps": 10}})
    variants = [Variant(f"d{d}", dataclasses.replace(
        cfg, task=dataclasses.replace(cfg.task, action_dim=d),
        agent=dataclasses.replace(cfg.agent, policy_average_steps=avg)), (0,))
        for d, avg in ((4, 5), (1, 0))]
    out = tmp_path_factory.mktemp("mixed") / "run"
    runner.train(variants, out, progress=False)
    return out


@pytest.fixture(scope="module")
def tiny_fine_run(tmp_path_factory) -> Path:
    """A finished tiny 4D run whose networks also see the fine inputs (`agent.fine_inputs`, the
    project default)."""
    from kamma_jax import runner
    from kamma_jax.rundir import Variant

    cfg = C.from_dict({**TINY, "robot": {**TINY["robot"], "episode_steps": 10},
                       "agent": {**TINY["agent"], "fine_inputs": 10.0}})
    out = tmp_path_factory.mktemp("fine") / "run"
    runner.train([Variant("fine", cfg, (0,))], out, progress=False)
    return out


@pytest.fixture(scope="session")
def tiny_grid(tmp_path_factory) -> Path:
    """The tiny grid (kamma + kamma-il, one seed, evaluated) run through its command line, once
    per session: pytest-xdist's workers share one copy (the first builds it under a file lock,
    the others wait for it), so tests must copy it before changing it."""
    base = tmp_path_factory.getbasetemp()
    shared = base.parent if "PYTEST_XDIST_WORKER" in os.environ else base
    out = shared / "tiny-grid"
    with open(shared / "tiny-grid.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (out / "results.json").is_file():
            res = subprocess.run([sys.executable, "-m", "kamma_jax.grid", "tiny", "--out", str(out),
                                  "--no-progress"], cwd=ROOT, capture_output=True, text=True,
                                 timeout=PATIENCE_S)
            assert res.returncode == 0, res.stderr
    return out
