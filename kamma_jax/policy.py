"""A trained policy from a run directory: wheel torques in N·m for an observation.

    from kamma_jax import policy
    pi = policy.load("runs/kamma-gv", agent=0)       # or agent="kamma-gv/seed20"
    pi.act([1.5, 0.0, 1.5, 0.0, 0.0, 0.0])           # -> 4 torques [fl, rl, fr, rr] in N·m

The observation is (v_cmd, omega_cmd, e_v, e_omega, a_v, a_omega) (`envs.OBS_FIELDS`), then
the previous step's four torques for a run trained with `task.obs_torques` and the two error
integrals with `task.obs_error_integral` (`envs.observation_fields`); a batch of shape (n, 6)
gives (n, 4). The run's saved policies are stacked over its agents; `load` picks one and hides
the 4-slot actor layout, the observation normaliser and the torque mapping.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax
import numpy as np

from kamma_jax import config as C
from kamma_jax.envs import SkidSteerEnv, action_to_torques
from kamma_jax.errors import UserError
from kamma_jax.packs import build_pack, measured_env, restore_policy
from kamma_jax.rundir import RunDir, read_variants


@dataclass(frozen=True)
class Policy:
    """One trained agent of a run: its label, config and env, and how it acts."""

    label: str
    cfg: C.ExperimentConfig
    env: SkidSteerEnv
    """The robot it is evaluated on: its run's, with the training randomisation off (as on the
    SPEC §7 ramp), so a rollout of a DR policy is the evaluation's episode."""
    params: Any
    """This agent's parameters (actor, normaliser and action layout): a pytree."""
    apply: Callable[[Any, jax.Array], jax.Array]
    """(params, observation) -> the env's brax action in [-1, 1]^4; pure, for use under jit."""

    @functools.cached_property
    def _jitted(self) -> Callable[[Any, jax.Array], jax.Array]:
        return jax.jit(self.apply)

    def action(self, obs: Any) -> np.ndarray:
        """The env's brax action in [-1, 1]^4 (what `env.step` takes)."""
        return np.asarray(self._jitted(self.params, np.asarray(obs, np.float32)))

    def act(self, obs: Any) -> np.ndarray:
        """Wheel torques [fl, rl, fr, rr] in N·m for one observation (6,) or a batch (n, 6) (more
        entries with task.obs_torques or task.obs_error_integral)."""
        return np.asarray(action_to_torques(self.action(obs), self.cfg.robot))


def _agent_index(labels: list[str], agent: int | str) -> int:
    if isinstance(agent, str):
        if agent not in labels:
            raise UserError(f"agent {agent!r} is not in this run; its agents are "
                            f"{', '.join(labels)}")
        return labels.index(agent)
    if not 0 <= agent < len(labels):
        raise UserError(f"agent {agent} does not exist; this run has agents 0..{len(labels) - 1} "
                        f"({', '.join(labels)})")
    return agent


def load(run_dir: str | Path, agent: int | str = 0) -> Policy:
    """The saved final policy of agent `agent` (index or label) of a finished run."""
    run = RunDir(run_dir)
    pack = build_pack(read_variants(run))
    i = _agent_index(pack.labels, agent)
    return _policy(pack, restore_policy(run, pack), i, measured_env(pack.cfg, pack.env))


def load_all(run_dir: str | Path) -> list[Policy]:
    """Every agent's saved final policy of a finished run, in agent order (restored once)."""
    run = RunDir(run_dir)
    pack = build_pack(read_variants(run))
    params, env = restore_policy(run, pack), measured_env(pack.cfg, pack.env)
    return [_policy(pack, params, i, env) for i in range(len(pack.labels))]


def _policy(pack: Any, params: Any, i: int, env: SkidSteerEnv) -> Policy:
    """Agent i of the stacked `params`, with its variant's config, on `env`."""
    mine = jax.tree.map(lambda x: x[i], (params, pack.specs))
    variant = next(v for v in pack.variants if pack.labels[i].startswith(f"{v.name}/"))
    return Policy(pack.labels[i], variant.cfg, env, mine,
                  lambda p, obs: pack.trainer.deterministic_action(p[0], p[1], obs))
