"""Brax's own SAC and PPO (`brax.training.agents`) on our env through its brax interface, next to
our trainer (the project default's core) at the same env count, network sizes, batch and update
ratio, in one process.

    python -m benchmarks.brax_baselines --envs 16 --steps 3200 --hidden 32 32   # CPU smoke
    python -m benchmarks.brax_baselines --envs 256 --steps 102400               # GPU

Compatibility shim (benchmark only, never in the library): brax 0.14.2's trainers call
`jax.device_put_replicated`, which JAX 0.11 no longer has; we define it as a stack over devices.
"""

from __future__ import annotations

import argparse
import functools
import time

import jax
import jax.numpy as jnp

from benchmarks.common import device_info, print_table, write_json
from benchmarks.trainer_throughput import trainer_rate
from kamma_jax import config as C
from kamma_jax.envs import SkidSteerEnv, TaskParams

if not hasattr(jax, "device_put_replicated"):
    jax.device_put_replicated = lambda x, devices: jax.tree.map(  # noqa: E731
        lambda a: jnp.stack([a] * len(devices)), x)


def run_brax(algo: str, envs: int, steps: int, hidden: tuple[int, ...], batch: int,
             updates: int) -> dict:
    """Train with brax; env steps/s is measured between the second and the last evaluation (the
    first epoch compiles), and `startup_s` is the rest of the wall time: what the run took beyond
    its steady rate (compile, prefill, the evaluations' own first compile)."""
    from brax.training.agents.ppo import networks as ppo_networks
    from brax.training.agents.ppo import train as ppo
    from brax.training.agents.sac import networks as sac_networks
    from brax.training.agents.sac import train as sac

    env = SkidSteerEnv(task=TaskParams(action_dim=4))
    marks: list[tuple[float, int]] = []

    def progress(step, _metrics):
        marks.append((time.perf_counter(), int(step)))

    t0 = time.perf_counter()
    if algo == "sac":
        factory = functools.partial(sac_networks.make_sac_networks, hidden_layer_sizes=hidden)
        sac.train(env, num_timesteps=steps, episode_length=100, num_envs=envs,
                  batch_size=batch, grad_updates_per_step=updates, num_evals=5,
                  min_replay_size=batch, max_replay_size=max(steps, batch),
                  network_factory=factory, progress_fn=progress, discounting=0.999,
                  num_eval_envs=16)
    else:
        factory = functools.partial(ppo_networks.make_ppo_networks,
                                    policy_hidden_layer_sizes=hidden,
                                    value_hidden_layer_sizes=hidden)
        ppo.train(env, num_timesteps=steps, episode_length=100, num_envs=envs,
                  unroll_length=10, num_minibatches=4, batch_size=envs,
                  num_evals=5, network_factory=factory, progress_fn=progress,
                  num_eval_envs=16)
    wall = time.perf_counter() - t0
    (t_a, s_a), (t_b, s_b) = marks[1], marks[-1]
    rate = (s_b - s_a) / (t_b - t_a) if t_b > t_a else float("nan")
    return {"trainer": f"brax {algo}", "envs": envs, "env_steps": steps, "wall_s": wall,
            "startup_s": wall - s_b / rate, "env_steps_per_s": rate}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--envs", type=int, default=256)
    ap.add_argument("--steps", type=int, default=102_400, help="env steps per brax trainer")
    ap.add_argument("--hidden", type=int, nargs="+", default=[512, 512, 128])
    ap.add_argument("--batch", type=int, default=512)
    ap.add_argument("--updates", type=int, default=16, help="gradient updates per env step")
    ap.add_argument("--algos", nargs="+", default=["sac", "ppo"])
    ap.add_argument("--json")
    args = ap.parse_args()
    base = C.override(C.ExperimentConfig(), [f"agent.hidden={args.hidden}",
                                             f"agent.batch_size={args.batch}"])
    info = device_info()
    ours = trainer_rate(args.envs, args.updates, 1, 20, base)
    rows = [{"trainer": f"kamma_jax {base.agent.core} (updates/step {args.updates})",
             "envs": args.envs, "env_steps": 20 * args.envs, "wall_s": None,
             "startup_s": ours["compile_s"], "env_steps_per_s": ours["env_steps_per_s"]}]

    def record() -> None:
        """Print the newest row and rewrite the JSON: a run cut off keeps its finished rows."""
        for r in rows:
            r["ours_over_this"] = rows[0]["env_steps_per_s"] / r["env_steps_per_s"]
        print(rows[-1], flush=True)
        write_json(args.json, {"info": info, "rows": rows})

    record()
    for algo in args.algos:
        rows.append(run_brax(algo, args.envs, args.steps, tuple(args.hidden), args.batch,
                             args.updates))
        record()
    print(f"\n{info['device']} (jax {info['jax']}, commit {info['commit']}, {info['date']})")
    print_table(rows, ["trainer", "envs", "env_steps", "wall_s", "startup_s", "env_steps_per_s",
                       "ours_over_this"])


if __name__ == "__main__":
    main()
