"""Cost of the friction cone: ms per control step (60 `mjx.step` in one `lax.scan`, vmapped over
the envs, constant action) for the pyramidal and the elliptic cone, both measured in one process,
compile time reported apart (first call less the median call).

    python -m benchmarks.friction_cone --envs 256 --steps 5 --repeats 5          # CPU
    python -m benchmarks.friction_cone --envs 256 4096 65536 --json PATH         # GPU
"""

from __future__ import annotations

import argparse
import time

import jax
import numpy as np

from benchmarks.common import report, timed
from benchmarks.env_throughput import rollout_fn
from kamma_jax.envs import RobotParams, SkidSteerEnv, TaskParams

CONES = ("pyramidal", "elliptic")


def measure(envs: list[int], steps: int, repeats: int) -> list[dict]:
    """One row per (env count, cone). The timed calls of the two cones alternate, so a change in
    machine load during the run hits both alike; each row is the median of its calls."""
    rows = []
    for n in envs:
        runs, compile_s, times = {}, {}, {cone: [] for cone in CONES}
        for cone in CONES:
            runs[cone] = rollout_fn(SkidSteerEnv(RobotParams(friction_cone=cone), TaskParams()), n, steps)
            compile_s[cone], _ = timed(runs[cone], 1)
        for _ in range(repeats):
            for cone in CONES:
                t0 = time.perf_counter()
                jax.block_until_ready(runs[cone]())
                times[cone].append(time.perf_counter() - t0)
        for cone in CONES:
            sec = float(np.median(times[cone]))
            rows.append({"cone": cone, "envs": n, "ms_per_control_step": 1e3 * sec / steps,
                         "physics_steps_per_s": n * steps * RobotParams().substeps / sec,
                         "compile_s": compile_s[cone] - sec})
            print(rows[-1], flush=True)
        rows[-1]["elliptic_over_pyramidal"] = (rows[-1]["ms_per_control_step"]
                                               / rows[-2]["ms_per_control_step"])
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--envs", type=int, nargs="+", default=[256])
    ap.add_argument("--steps", type=int, default=10, help="control steps per timed call")
    ap.add_argument("--repeats", type=int, default=5, help="timed calls per cone, alternating")
    ap.add_argument("--json", help="write the rows here")
    args = ap.parse_args()
    rows = measure(args.envs, args.steps, args.repeats)
    report("friction cone", rows, ["cone", "envs", "ms_per_control_step", "physics_steps_per_s",
                                   "compile_s", "elliptic_over_pyramidal"], args.json,
           "sphere wheels, Newton 4 / ls 8")


if __name__ == "__main__":
    main()
