"""Shared, compiled-once fixtures: the env and its jitted functions, a tiny trainer."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import jax
import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from envs import Randomization, RobotParams, SkidSteerEnv, TaskParams  # noqa: E402
from kamma_jax import config as C  # noqa: E402

TINY = {
    "agent": {"hidden": [32, 32], "batch_size": 64, "replay_capacity": 4000,
              "learning_starts": 64, "updates_per_step": 2},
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
    from kamma_jax.runner import make_env
    from kamma_jax.trainer import Trainer

    return Trainer(make_env(tiny_cfg), tiny_cfg)


def with_algo(cfg: C.ExperimentConfig, algo: str) -> C.ExperimentConfig:
    return dataclasses.replace(cfg, agent=dataclasses.replace(cfg.agent, algo=algo))
