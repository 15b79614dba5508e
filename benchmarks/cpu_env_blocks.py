"""jaxlib < 0.11's CPU hang in batched LAPACK (docs/training.md): one jitted full-torque env step
from reset, as one vmap over all envs and as the trainer steps it on the CPU, a scan over blocks
(`kamma_jax.trainer.blocked_vmap`). Each try runs in its own process under a time limit, since a
hung one never returns; the table says how many tries finished and their seconds per step.

    python -m benchmarks.cpu_env_blocks --envs 1024 2048 4096 --block 512 --tries 3
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

import jax
import jax.numpy as jnp

from benchmarks.common import device_info, print_table, write_json
from kamma_jax.envs import RobotParams, SkidSteerEnv, TaskParams
from kamma_jax.trainer import blocked_vmap


def one_try(envs: int, block: int | None) -> dict:
    """Run the step twice in this process (the first call compiles) and time the second."""
    env = SkidSteerEnv(RobotParams(), TaskParams())
    state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), envs))
    action = jnp.ones((envs, env.action_size))
    step = jax.jit(blocked_vmap(env.step, block))
    state = jax.block_until_ready(step(state, action))
    t0 = time.perf_counter()
    jax.block_until_ready(step(state, action))
    return {"step_s": time.perf_counter() - t0}


def measure(envs: int, block: int | None, tries: int, timeout: float) -> dict:
    """`tries` processes of `one_try`; those past `timeout` seconds count as hung."""
    done = []
    for _ in range(tries):
        cmd = [sys.executable, "-m", "benchmarks.cpu_env_blocks", "--one", str(envs),
               str(block or 0)]
        try:
            out = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=True)
        except subprocess.TimeoutExpired:
            continue
        done.append(json.loads(out.stdout.strip().splitlines()[-1]))
    steps = sorted(d["step_s"] for d in done)
    row = {"envs": envs, "mode": f"blocks of {block}" if block else "one vmap",
           "finished": f"{len(done)} of {tries}",
           "s_per_step": f"{steps[0]:.2f}–{steps[-1]:.2f}" if steps else "—"}
    print(row, flush=True)
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--envs", type=int, nargs="+", default=[1024, 2048])
    ap.add_argument("--block", type=int, default=512, help="envs per block of the blocked step")
    ap.add_argument("--tries", type=int, default=3, help="processes per env count and mode")
    ap.add_argument("--timeout", type=float, default=150.0, help="seconds before a try is hung")
    ap.add_argument("--modes", nargs="+", default=["vmap", "blocks"], choices=["vmap", "blocks"])
    ap.add_argument("--one", type=int, nargs=2, metavar=("ENVS", "BLOCK"),
                    help=argparse.SUPPRESS)
    ap.add_argument("--json", help="write the rows here")
    args = ap.parse_args()
    if args.one:
        print(json.dumps(one_try(args.one[0], args.one[1] or None)))
        return
    if "blocks" in args.modes and any(n % args.block for n in args.envs):
        ap.error(f"--block {args.block} must divide every --envs value {args.envs}")
    rows = [measure(n, args.block if m == "blocks" else None, args.tries, args.timeout)
            for n in args.envs for m in args.modes]
    info = device_info()
    print(f"\n{info}\n")
    print_table(rows, ["envs", "mode", "finished", "s_per_step"])
    write_json(args.json, {"device": info, "rows": rows})


if __name__ == "__main__":
    main()
