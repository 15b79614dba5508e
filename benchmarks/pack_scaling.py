"""Pack scaling: wall time per training iteration of one compiled pack against the number of
agents packed into it, at a fixed env count per agent, and the raw physics beside it.

    python -m benchmarks.pack_scaling --smoke --agents 1 2 --envs 4 --iterations 10 --raw-envs 4  # CPU
    python -m benchmarks.pack_scaling --json benchmarks/raw/DATE_CARD_pack_scaling.json           # GPU

A pack of n agents is what `train.py --seeds n` trains (`kamma_jax.packs.single`): n copies of
one config (default: the project default with the GV curriculum, the README command) with
seeds seed, seed+1, ...; the thesis grid's packs mix learner variants, which share array shapes
and so cost the same. Per row: compile of the training chunk, milliseconds per iteration
(median of `--repeats` timed chunks of `--iterations` iterations after one warm-up chunk; one
iteration = every env of every agent steps once, plus the agents' gradient updates), env steps/s
per agent and in total, and the device's peak memory (`device.memory_stats()`, "n/a" where the
backend has none; the process peak after the row, rows run smallest first so it is that row's).
The raw rollout (`benchmarks.env_throughput`, constant action, no learning) at `--raw-envs`
shows what the physics alone costs at one agent's env count and at the largest pack's.

One agent is called latency-bound when the largest pack's iteration costs less than half of
n_max times one agent's, i.e. packing fills a device one agent leaves mostly idle.
"""

from __future__ import annotations

import argparse
import time

import jax

from benchmarks.common import SMOKE_CONFIG, device_info, print_table, write_json
from benchmarks.env_throughput import measure
from kamma_jax import config as C
from kamma_jax.packs import build_pack, single


def peak_memory_gib() -> float | str:
    """Peak bytes in use on the first device so far, in GiB, or 'n/a' without memory stats."""
    stats = jax.devices()[0].memory_stats()
    if not stats or "peak_bytes_in_use" not in stats:
        return "n/a"
    return stats["peak_bytes_in_use"] / 2**30


def pack_row(cfg: C.ExperimentConfig, agents: int, iterations: int, repeats: int) -> dict:
    """Compile and time one pack of `agents` copies of `cfg` (consecutive seeds)."""
    pack = build_pack(single(C.override(cfg, [f"train.num_seeds={agents}"])))
    trainer, specs = pack.trainer, pack.specs
    state = jax.block_until_ready(trainer.init(specs))
    t0 = time.perf_counter()
    compiled = trainer.run_chunk.lower(state, specs, iterations).compile()
    compile_s = time.perf_counter() - t0
    state, m = compiled(state, specs)  # warm-up: first execution
    jax.block_until_ready(m)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        state, m = compiled(state, specs)
        jax.block_until_ready(m)
        times.append(time.perf_counter() - t0)
    sec = sorted(times)[len(times) // 2]
    envs = cfg.train.num_envs
    per_agent = envs * iterations / sec
    return {"agents": agents, "envs_total": agents * envs, "compile_s": compile_s,
            "ms_per_iteration": 1e3 * sec / iterations,
            "env_steps_per_s_per_agent": per_agent, "env_steps_per_s_total": agents * per_agent,
            "peak_memory_gib": peak_memory_gib()}


def latency_verdict(rows: list[dict], raw: list[dict], substeps: int) -> tuple[bool | None, str]:
    """Whether one agent is latency-bound (module docstring) and a sentence saying why."""
    ok = [r for r in rows if "error" not in r]
    one = next((r for r in ok if r["agents"] == 1), None)
    if one is None or len(ok) < 2:
        return None, "needs the 1-agent row and one larger pack"
    big = max(ok, key=lambda r: r["agents"])
    ratio = big["ms_per_iteration"] / one["ms_per_iteration"]
    bound = ratio < big["agents"] / 2
    text = (f"1 agent: {one['ms_per_iteration']:.1f} ms per iteration; {big['agents']} agents: "
            f"{big['ms_per_iteration']:.1f} ms ({ratio:.1f}x the time for {big['agents']}x the "
            f"work): one agent is {'' if bound else 'not '}latency-bound")
    if raw:
        r0 = raw[0]
        text += (f". Raw physics at {r0['envs']:,} envs: {r0['ms_per_control_step']:.1f} ms per "
                 f"control step = {r0['ms_per_control_step'] / substeps:.3f} ms per mjx.step")
        for r in raw[1:]:
            text += (f"; at {r['envs']:,} envs {r['ms_per_control_step']:.1f} ms "
                     f"({r['envs'] / r0['envs']:.0f}x the envs)")
    return bound, text


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--agents", type=int, nargs="+", default=[1, 9, 45, 90, 180])
    ap.add_argument("--envs", type=int, default=256, help="envs per agent")
    ap.add_argument("--iterations", type=int, default=20, help="iterations per timed chunk")
    ap.add_argument("--repeats", type=int, default=3, help="timed chunks per row (median)")
    ap.add_argument("--raw-envs", type=int, nargs="*",
                    help="env counts of the raw rollout (default: --envs and the largest pack's)")
    ap.add_argument("--config", help="YAML config of every agent (default: project default, GV)")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE")
    ap.add_argument("--smoke", action="store_true", help="tiny networks and replay (CPU check)")
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    base = C.load(args.config) if args.config else C.ExperimentConfig()
    sets = (([] if args.config else ["curriculum.kind=gv"]) + (SMOKE_CONFIG if args.smoke else [])
            + [f"train.num_envs={args.envs}"] + args.set)
    cfg = C.override(base, sets)
    raw_envs = args.raw_envs if args.raw_envs is not None else [args.envs,
                                                                max(args.agents) * args.envs]
    info = device_info()
    payload: dict = {"info": info, "args": vars(args), "raw": [], "rows": []}
    if raw_envs:  # first: its memory is small, so the peaks below are the packs'
        payload["raw"] = measure(cfg.robot, sorted(set(raw_envs)), 10, args.repeats)
    for n in sorted(args.agents):
        try:
            row = pack_row(cfg, n, args.iterations, args.repeats)
        except jax.errors.JaxRuntimeError as err:  # e.g. out of device memory: say so, go on
            row = {"agents": n, "envs_total": n * args.envs,
                   "error": str(err).splitlines()[0][:200]}
        payload["rows"].append(row)
        print(row, flush=True)
        write_json(args.json, payload)
    one = next((r for r in payload["rows"] if r["agents"] == 1 and "error" not in r), None)
    for r in payload["rows"]:
        if one and "error" not in r:
            r["total_over_1_agent"] = r["env_steps_per_s_total"] / one["env_steps_per_s_total"]
    bound, text = latency_verdict(payload["rows"], payload["raw"], cfg.robot.substeps)
    payload["latency_bound"], payload["verdict"] = bound, text
    print(f"\npacks on {info['device']} (jax {info['jax']}, commit {info['commit']}, "
          f"{info['date']}); {args.envs} envs per agent, {args.iterations} iterations per chunk, "
          f"updates/step {cfg.agent.updates_per_step}, hidden {list(cfg.agent.hidden)}")
    print_table(payload["rows"], ["agents", "envs_total", "compile_s", "ms_per_iteration",
                                  "env_steps_per_s_per_agent", "env_steps_per_s_total",
                                  "total_over_1_agent", "peak_memory_gib", "error"])
    print(text)
    write_json(args.json, payload)


if __name__ == "__main__":
    main()
