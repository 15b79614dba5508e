"""Agents placed over several devices (two forced host CPU devices) train as on one device."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import orbax.checkpoint as ocp
import yaml

from kamma_jax.trainer import AgentSpec, stack_specs
from tests.conftest import PATIENCE_S, TINY

ROOT = Path(__file__).resolve().parent.parent


def test_two_devices_give_the_single_device_result(tmp_path, tiny_trainer, tiny_cfg):
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(yaml.safe_dump({**TINY, "name": "tiny",
                                   "train": {**TINY["train"], "num_seeds": 2, "episodes": 2}}))
    env = {**os.environ,
           "XLA_FLAGS": os.environ["XLA_FLAGS"] + " --xla_force_host_platform_device_count=2"}
    out = subprocess.run([sys.executable, "train.py", "--no-progress", "--config", str(cfg),
                          "--run-dir", str(tmp_path / "run")], cwd=ROOT, env=env,
                         capture_output=True, text=True, timeout=PATIENCE_S)
    assert out.returncode == 0, out.stderr
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["devices"] == 2 and summary["sharded_over_devices"] is True

    specs = stack_specs([AgentSpec.from_config(tiny_cfg, s) for s in (20, 21)])
    state = tiny_trainer.init(specs)
    for _ in range(2):  # episodes 2 x 100 steps / 4 envs = 50 iterations = 2 chunks of 25
        state, _ = tiny_trainer.run_chunk(state, specs, 25)
    sharded = ocp.StandardCheckpointer().restore((tmp_path / "run" / "policy").absolute(),
                                                 jax.device_get(state.agent.shipped_params))
    # Each forced host device has its own thread pool, so float sums are ordered differently and
    # the yaw rate (numerical noise, ~1e-7 rad/s) differs; Adam turns the tiny gradients of the
    # weights on the yaw inputs into full-size steps. So compare what the actors do on states
    # without yaw, where both runs must agree: to 1e-2 N·m (3e-3 seen), far inside the gap
    # between the two agents, which a seed or agent mixed up between devices would show.
    grid = np.stack(np.meshgrid(np.linspace(1, 2, 5), np.linspace(-1, 1, 9)), -1).reshape(-1, 2)
    obs = jax.numpy.asarray(np.column_stack([grid[:, 0], 0 * grid[:, 0], grid[:, 1],
                                             0 * grid[:, 0], 2 * grid[:, 1], 0 * grid[:, 0]]))
    act = jax.vmap(tiny_trainer.ddpg.policy, in_axes=(0, None))
    across, alone = act(sharded, obs), act(state.agent.shipped_params, obs)
    np.testing.assert_allclose(across, alone, atol=1e-2)
    assert np.abs(alone[0] - alone[1]).max() > 0.1  # two different agents (0.88 N·m apart)
