"""Cost of the friction cone: ms per control step (60 `mjx.step` in one `lax.scan`, vmapped over
the envs, constant action) for the pyramidal and the elliptic cone, both measured in one process,
compile time reported apart.

    python -m benchmarks.friction_cone --envs 256 --steps 5 --repeats 2          # CPU
    python -m benchmarks.friction_cone --envs 256 4096 65536 --json PATH         # GPU
"""

from __future__ import annotations

import argparse

from benchmarks.common import device_info, print_table, timed, write_json
from benchmarks.env_throughput import rollout_fn
from envs import RobotParams, SkidSteerEnv, TaskParams

CONES = ("pyramidal", "elliptic")


def measure(envs: list[int], steps: int, repeats: int) -> list[dict]:
    """One row per (env count, cone); the cones alternate at each env count."""
    rows = []
    for n in envs:
        for cone in CONES:
            robot = RobotParams(friction_cone=cone)
            first, sec = timed(rollout_fn(SkidSteerEnv(robot, TaskParams()), n, steps), repeats)
            rows.append({"cone": cone, "envs": n, "ms_per_control_step": 1e3 * sec / steps,
                         "physics_steps_per_s": n * steps * robot.substeps / sec,
                         "compile_s": first - sec})
            print(rows[-1], flush=True)
        pyr, ell = rows[-2]["ms_per_control_step"], rows[-1]["ms_per_control_step"]
        rows[-1]["elliptic_over_pyramidal"] = ell / pyr
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--envs", type=int, nargs="+", default=[256])
    ap.add_argument("--steps", type=int, default=10, help="control steps per timed call")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", help="write the rows here")
    args = ap.parse_args()
    rows = measure(args.envs, args.steps, args.repeats)
    info = device_info()
    print(f"\nfriction cone on {info['device']} (jax {info['jax']}, commit {info['commit']}, "
          f"{info['date']}; sphere wheels, Newton 4 / ls 8)")
    print_table(rows, ["cone", "envs", "ms_per_control_step", "physics_steps_per_s", "compile_s",
                       "elliptic_over_pyramidal"])
    write_json(args.json, {"info": info, "rows": rows})


if __name__ == "__main__":
    main()
