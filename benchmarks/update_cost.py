"""What one gradient update of the project default costs, and what fewer kernels would save.

    python -m benchmarks.update_cost --agents 1 --updates 4 --capacity 4096      # CPU smoke
    python -m benchmarks.update_cost --agents 1 3 --updates 64                   # GPU

An update (replay gather, TD3's twin LayerNorm critics, the actor step every second update,
Adam, the soft targets) is latency-bound on the GPU (benchmarks/RESULTS.md §9: ~0.5 ms alone,
0.1 ms per agent-update in a pack of 90). Each row times `updates` updates in one scan, `agents`
agents vmapped, on a replay filled with random transitions, with two choices that leave the
arithmetic alone and change the kernel count:
- critic `ensemble` (the library's since 2026-12-25: the heads as one vmapped MLP, one batched
  matmul per layer) or `heads` (one MLP per head, the
  library's before; kept here as the before of that change);
- Adam on `leaves` (the library's) or `flat` (one flattened vector per network, `optax.flatten`;
  measured no faster on an H200, benchmarks/RESULTS.md §8).
"""

from __future__ import annotations

import argparse
import itertools
import time

import flax.linen as nn
import jax
import jax.numpy as jnp
import optax

from benchmarks.common import report
from kamma_jax import config as C
from kamma_jax import replay
from kamma_jax.ddpg import DDPG
from kamma_jax.envs import SkidSteerEnv
from kamma_jax.networks import MLP
from kamma_jax.trainer import SLOTS, AgentSpec, stack_specs


class HeadsCritic(nn.Module):
    """`heads` Q(s, a) MLPs applied one after another (kamma_jax.networks.Critic before
    2026-12-25); returns shape (..., heads) like the library's critic."""

    hidden: tuple[int, ...]
    heads: int = 1

    @nn.compact
    def __call__(self, obs: jax.Array, action: jax.Array,
                 layernorm: jax.Array | bool = False) -> jax.Array:
        x = jnp.concatenate([obs, action], axis=-1)
        return jnp.stack([MLP(self.hidden, 1)(x, layernorm)[..., 0] for _ in range(self.heads)],
                         axis=-1)


def learner(cfg: C.AgentConfig, obs_dim: int, ensemble: bool, flat: bool) -> DDPG:
    """The library's DDPG, with the per-head critic where not `ensemble` and Adam flattened
    where `flat`."""
    ddpg = DDPG(cfg, obs_dim, SLOTS)
    if not ensemble:
        ddpg.critic = HeadsCritic(tuple(cfg.hidden), cfg.critic_heads)
    if flat:
        ddpg.actor_tx = optax.flatten(optax.adam(cfg.actor_lr))
        ddpg.critic_tx = optax.flatten(optax.adam(cfg.critic_lr))
    return ddpg


def filled_replay(key: jax.Array, obs_dim: int, capacity: int) -> replay.Replay:
    """A full buffer of random transitions (the update's cost does not depend on the values)."""
    ks = jax.random.split(key, 3)
    data = replay.Transition(
        jax.random.normal(ks[0], (capacity, obs_dim)), jax.random.uniform(ks[1], (capacity, SLOTS)),
        jax.random.normal(ks[2], (capacity,)), jax.random.normal(ks[0], (capacity, obs_dim)),
        jnp.zeros((capacity,)), jnp.zeros((capacity,)))
    return replay.Replay(data, jnp.asarray(capacity, jnp.int32), jnp.asarray(capacity, jnp.int32))


def update_rate(base: C.ExperimentConfig, obs_dim: int, agents: int, updates: int,
                capacity: int, ensemble: bool, flat: bool, repeats: int) -> dict:
    """Median seconds of `updates` updates of `agents` vmapped agents, compile apart."""
    cfg = base.agent
    ddpg = learner(cfg, obs_dim, ensemble, flat)
    delay = cfg.policy_delay if cfg.core == "td3" else 1
    specs = stack_specs([AgentSpec.from_config(base, base.train.seed + i) for i in range(agents)])
    keys = jax.random.split(jax.random.key(0), agents)
    states = jax.vmap(ddpg.init)(keys)
    buffers = jax.vmap(lambda k: filled_replay(k, obs_dim, capacity))(keys)

    def one_agent(agent, buffer, core, key):
        def group(agent, k):
            for j in range(delay):
                kb, kt = jax.random.split(jax.random.fold_in(k, j))
                agent, m = ddpg.update(agent, replay.sample(buffer, kb, cfg.batch_size), kt,
                                       core, actor=j == 0)
            return agent, m["critic_loss"]
        return jax.lax.scan(group, agent, jax.random.split(key, updates // delay))

    run = jax.jit(jax.vmap(one_agent))
    t0 = time.perf_counter()
    jax.block_until_ready(run(states, buffers, specs.core, keys))
    first = time.perf_counter() - t0
    times = []
    for r in range(repeats):
        ks = jax.random.split(jax.random.key(r + 1), agents)
        t0 = time.perf_counter()
        states, losses = run(states, buffers, specs.core, ks)
        jax.block_until_ready(losses)
        times.append(time.perf_counter() - t0)
    sec = sorted(times)[len(times) // 2]
    return {"agents": agents, "updates": updates, "critic": "ensemble" if ensemble else "heads",
            "adam": "flat" if flat else "leaves", "ms_per_update": 1e3 * sec / updates,
            "ms_per_agent_update": 1e3 * sec / (updates * agents), "compile_s": first - sec}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--agents", type=int, nargs="+", default=[1, 3])
    ap.add_argument("--updates", type=int, default=64, help="updates per timed scan")
    ap.add_argument("--capacity", type=int, default=1_000_000, help="filled replay slots")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--config", default="configs/kamma.yaml")
    ap.add_argument("--json")
    args = ap.parse_args()
    base = C.load(args.config)
    if args.updates <= 0 or args.capacity < base.agent.batch_size or args.repeats <= 0:
        ap.error(f"--updates ({args.updates}) and --repeats ({args.repeats}) must be positive and "
                 f"--capacity ({args.capacity}) at least the batch ({base.agent.batch_size})")
    obs_dim = SkidSteerEnv(base.robot, base.task).observation_size
    rows = []
    for a, ens, flat in itertools.product(args.agents, (False, True), (False, True)):
        row = update_rate(base, obs_dim, a, args.updates, args.capacity, ens, flat, args.repeats)
        rows.append(row)
        print(row, flush=True)
    report("updates", rows, ["agents", "updates", "critic", "adam", "ms_per_update",
                             "ms_per_agent_update", "compile_s"], args.json,
           f"batch {base.agent.batch_size}, hidden {base.agent.hidden}, "
           f"{base.agent.critic_heads} critic heads, {args.capacity} replay slots")


if __name__ == "__main__":
    main()
