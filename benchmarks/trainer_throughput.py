"""Our trainer's env steps/s and gradient updates/s against the raw rollout, in one process.

    python -m benchmarks.trainer_throughput --envs 16 --iterations 5                    # CPU
    python -m benchmarks.trainer_throughput --envs 256 1024 4096 --updates 16 1 --agents 1 5
    python -m benchmarks.trainer_throughput --envs 256 --updates 64 --probes 0 16   # probe cost

`--probes K`: every agent also steps K learner-vs-Controller probe pairs (`probe.envs`, the
evidence of issue 13's triggered hand-over; its rows are clock agents, which train alike with
or without them), so that their cost is a ratio of one process.
"""

from __future__ import annotations

import argparse
import itertools
import time

import jax

from benchmarks.common import report
from benchmarks.env_throughput import measure
from kamma_jax import config as C
from kamma_jax.envs import SkidSteerEnv
from kamma_jax.trainer import AgentSpec, Trainer, actor_period, stack_specs


def trainer_rate(num_envs: int, updates: int, agents: int, iterations: int,
                 base: C.ExperimentConfig, probes: int = 0) -> dict:
    cfg = C.override(base, [f"train.num_envs={num_envs}", f"agent.updates_per_step={updates}",
                            f"train.chunk_iterations={iterations}", "agent.learning_starts=512",
                            f"probe.envs={probes}"])
    env = SkidSteerEnv(cfg.robot, cfg.task)
    trainer = Trainer(env, cfg, actor_period=actor_period([cfg.agent]))
    specs = stack_specs([AgentSpec.from_config(cfg, cfg.train.seed + i) for i in range(agents)])
    t0 = time.perf_counter()
    state = trainer.init(specs)
    state, m = trainer.run_chunk(state, specs, iterations)
    jax.block_until_ready(m)
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    state, m = trainer.run_chunk(state, specs, iterations)
    jax.block_until_ready(m)
    sec = time.perf_counter() - t0
    return {"envs": num_envs, "agents": agents, "updates_per_step": updates, "probe_pairs": probes,
            "env_steps_per_s": agents * num_envs * iterations / sec,
            "updates_per_s": agents * updates * iterations / sec,
            "ms_per_iteration": 1e3 * sec / iterations, "compile_s": first - sec}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--envs", type=int, nargs="+", default=[16])
    ap.add_argument("--updates", type=int, nargs="+", default=[16, 1])
    ap.add_argument("--agents", type=int, nargs="+", default=[1])
    ap.add_argument("--probes", type=int, nargs="+", default=[0],
                    help="probe pairs per agent (probe.envs), one row each")
    ap.add_argument("--iterations", type=int, default=20, help="iterations per timed chunk")
    ap.add_argument("--config", default="configs/kamma.yaml")
    ap.add_argument("--json")
    args = ap.parse_args()
    base = C.load(args.config)
    raw = {r["envs"]: r for r in measure(base.robot, sorted({n * a for n in args.envs
                                                           for a in args.agents}), 10, 3)}
    rows = []
    for n, a, u, k in itertools.product(args.envs, args.agents, args.updates, args.probes):
        row = trainer_rate(n, u, a, args.iterations, base, k)
        row["raw_env_steps_per_s"] = raw[n * a]["control_steps_per_s"]
        row["ratio_to_raw"] = row["env_steps_per_s"] / row["raw_env_steps_per_s"]
        rows.append(row)
        print(row, flush=True)
    report("trainer", rows, ["envs", "agents", "updates_per_step", "probe_pairs", "env_steps_per_s",
                             "updates_per_s", "raw_env_steps_per_s", "ratio_to_raw",
                             "ms_per_iteration", "compile_s"], args.json,
           "raw = constant-action rollout of agents x envs envs")


if __name__ == "__main__":
    main()
