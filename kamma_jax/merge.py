"""Merge grid results trained in several programs or sessions into one grid's results folder.

A grid too large for one session's device time runs as several `python -m kamma_jax.grid
GRID --variants ...` (or `--first-seed`) calls into separate folders; this assembles them into
the grid they are parts of (a variant in several parts with other seeds gets all of them),
after checking that they are: each variant's stored config must equal the grid
file's (names and descriptions aside), and every part must have been evaluated on the same
ramp against the same Controller. Nothing is retrained or copied: run directories stay where
they are and results.json points to them.

    python -m kamma_jax.merge tuned --out results/tuned results/gpu-tuned7a results/gpu-tuned7b \\
        results/gpu-project-default --rename project-default=kamma project-default-gv=kamma-gv
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from kamma_jax import config as C
from kamma_jax import plots, stats
from kamma_jax.errors import ArgumentParser, UserError, finish, reading_input, run_command
from kamma_jax.evaluate import GRADE_ORDER, METRICS
from kamma_jax.grid import FINAL_HANDOVER_KEY, HANDOVER_KEYS, load_grid, tables_md
from kamma_jax.rundir import write_text

IGNORED_FIELDS = ("name", "description")
"""Config fields that label a variant without changing what it trains."""

PROTOCOL_KEYS = ("commands", "full_torque_bound", "controller")
"""results.json entries every part must share: the evaluation ramp and the Controller on it."""

PROTOCOL_RTOL = 1e-3
"""How far one Controller evaluation may differ from another's and be the same: batched physics
rounds differently between programs and cards (up to 2e-4 relative in smoothness, 2e-5 in
tracking error over 70 stored runs), while any change of model or ramp moves them by percent."""


def resolved(cfg: C.ExperimentConfig) -> C.ExperimentConfig:
    """`cfg` with `agent.critics` 0 ("what the core needs") replaced by the count it means."""
    return dataclasses.replace(cfg, agent=dataclasses.replace(cfg.agent,
                                                              critics=cfg.agent.critic_heads))


def dotted_keys(d: dict[str, Any], prefix: str = "") -> set[str]:
    """The dotted names of a nested config mapping's leaves."""
    out: set[str] = set()
    for k, v in d.items():
        out |= dotted_keys(v, f"{prefix}{k}.") if isinstance(v, dict) else {prefix + k}
    return out


def config_mismatch(stored: dict[str, Any], wanted: C.ExperimentConfig,
                    allow_absent: set[str]) -> str:
    """Why a part's stored config is not the grid's variant ('' if it is): fields with other
    values, and fields the stored config lacks (code before them wrote it) unless `allow_absent`
    names them. An absent field counts at its default, so one the grid sets otherwise differs."""
    with reading_input():
        got = resolved(C.from_dict(stored))
    differ = [f for f in C.differing_fields(got, resolved(wanted)) if f not in IGNORED_FIELDS]
    absent = sorted(dotted_keys(C.to_dict(wanted)) - dotted_keys(stored) - allow_absent
                    - set(differ))
    why = [f"differs in {', '.join(differ)}"] if differ else []
    if absent:
        why.append(f"lacks {', '.join(absent)} (older code: --allow-absent those of them it ran "
                   "at their defaults)")
    return "; ".join(why)


def parse_renames(pairs: list[str]) -> dict[str, str]:
    """`OLD=NEW` pairs as a mapping; errors name the bad pair."""
    out = {}
    for pair in pairs:
        old, sep, new = pair.partition("=")
        if not sep or not old or not new:
            raise UserError(f"--rename {pair!r}: expected OLD=NEW (a variant's name in the inputs, "
                            "then the name to use)")
        if old in out:
            raise UserError(f"--rename names {old!r} twice")
        out[old] = new
    return out


def part_file(path: Path) -> Path:
    """A part's results file: `path` itself if it is a file (a grid's results.json kept under
    another name), else the folder's results.json; its run directories are named from its
    folder."""
    f = path if path.is_file() else path / "results.json"
    if not f.is_file():
        raise UserError(f"{path} holds no results.json; pass folders written by "
                        "`python -m kamma_jax.grid ... --out`, or their results files")
    return f


def read_part(f: Path) -> dict[str, Any]:
    """A part's results from its file (`part_file`); a clear error if they are not JSON."""
    try:
        return json.loads(f.read_text())
    except json.JSONDecodeError as err:
        raise UserError(f"{f} is not valid JSON ({err.msg}, line {err.lineno})") from None


def same_protocol(a: dict[str, Any], b: dict[str, Any]) -> list[str]:
    """What differs between two parts' evaluations: the ramp's commands (exactly), the
    full-torque bound and each Controller metric both hold (to PROTOCOL_RTOL)."""
    def close(x: Any, y: Any, rtol: float) -> bool:
        x, y = np.asarray(x, float), np.asarray(y, float)
        return x.shape == y.shape and bool(np.allclose(x, y, rtol=rtol, atol=1e-9))

    bad = [] if close(a["commands"], b["commands"], 0.0) else ["commands"]
    bad += [] if close(a["full_torque_bound"], b["full_torque_bound"], PROTOCOL_RTOL) else [
        "full_torque_bound"]
    return bad + [f"controller {m}" for m in sorted(set(a["controller"]) & set(b["controller"]))
                  if not close(a["controller"][m], b["controller"][m], PROTOCOL_RTOL)]


PER_SEED_KEYS = ("seeds", "agents", "seed_run_dirs", *METRICS, "convergence_episode",
                 "q_mean_range", "q_mean_final", *HANDOVER_KEYS, FINAL_HANDOVER_KEY)
"""A grid variant's lists with one entry per seed (kamma_jax.grid.run_grid), joined in order."""


def join_seeds(row: dict[str, Any], more: dict[str, Any], name: str) -> None:
    """Append `more`'s seeds of variant `name` to `row` (more seeds of the same experiment from
    another part, e.g. a grid run again with --first-seed); the seeds must not overlap."""
    if both := sorted(set(row["seeds"]) & set(more["seeds"])):
        raise UserError(f"variant {name!r} has seeds {both} in two parts ({row['parts'][-1]} and "
                        f"{more['parts'][0]}); pass one of them")
    if lacking := [k for k in PER_SEED_KEYS if (k in row) != (k in more)]:
        raise UserError(f"variant {name!r}: {more['parts'][0]} and {row['parts'][-1]} differ in "
                        f"which per-seed results they hold ({', '.join(lacking)}): grid code of "
                        "another time; merge parts written by the same code")
    for k in PER_SEED_KEYS:
        if k in row:
            row[k] = row[k] + more[k]
    grades = row["stability"]["per_seed"] + more["stability"]["per_seed"]
    row["stability"] = {"per_seed": grades, "grade": max(grades, key=GRADE_ORDER.index)}
    row["parts"] = row["parts"] + more["parts"]


def merge(grid_spec: str, parts: list[Path], out: Path, renames: dict[str, str],
          partial: bool = False, allow_absent: tuple[str, ...] = ()) -> dict[str, Any]:
    """The merged results of `parts` as the grid `grid_spec`'s (a name in configs/grids/ or a
    path); `partial` allows variants still missing (the tables then hold the ones present);
    `allow_absent`: config fields a part's code did not have yet, accepted at their defaults.
    Raises UserError naming what does not fit."""
    with reading_input():
        grid = load_grid(grid_spec)
    merged: dict[str, Any] = {"grid": grid.name, "seeds": list(grid.seeds), "variants": {},
                              "packs": [], "parts": []}
    first: tuple[Path, dict[str, Any]] | None = None
    used = set()
    for path in parts:
        f = part_file(path)
        res = read_part(f)
        rel = Path(os.path.relpath(f.parent.resolve(), out.resolve()))
        if first is None:
            first = (path, res)
        elif bad := same_protocol(first[1], res):
            raise UserError(f"{path} was evaluated differently from {first[0]} (other "
                            f"{', '.join(bad)}): parts of one grid must share the ramp and the "
                            "Controller")
        kept, ignored = [], []
        for old, row in res["variants"].items():
            name = renames.get(old, old)
            if old in renames:
                used.add(old)
            if name not in grid.variants:
                ignored.append(old)
                continue
            if bad := config_mismatch(row["config"], grid.variants[name], set(allow_absent)):
                raise UserError(f"{path}: variant {old!r} is not the grid's {name!r}: {bad}")
            seeds = row.get("seeds", res["seeds"])  # grids before per-variant seed counts
            row = {**row, "seeds": seeds, "run_dir": str(rel / row["run_dir"]),
                   "parts": [str(path)], "seed_run_dirs": [str(rel / row["run_dir"])] * len(seeds)}
            if name in merged["variants"]:
                join_seeds(merged["variants"][name], row, name)
            else:
                merged["variants"][name] = row
            kept.append(old)
        merged["packs"] += [{**p, "run_dir": str(rel / p["run_dir"]), "part": str(path)}
                            for p in res["packs"] if set(p["variants"]) & set(kept)]
        merged["parts"].append({"path": str(path), "grid": res["grid"], "variants": kept,
                                "ignored": ignored,
                                "wall_s": res.get("wall_s"), "device": res.get("device")})
    if first is None:
        raise UserError("no parts given: pass the folders of the grid's runs")
    if unused := sorted(set(renames) - used):
        raise UserError(f"--rename: no part has a variant {', '.join(map(repr, unused))}")
    missing = [n for n in grid.variants if n not in merged["variants"]]
    if missing and not partial:
        raise UserError(f"the parts lack {', '.join(missing)} of grid {grid.name!r}; run them, or "
                        "pass --partial for tables of the variants present")
    merged.update({k: first[1][k] for k in (*PROTOCOL_KEYS, "stability_rule")})
    merged["seeds"] = sorted({s for r in merged["variants"].values() for s in r["seeds"]})
    present = [n for n in grid.variants if n in merged["variants"]]
    merged["variants"] = {n: merged["variants"][n] for n in present}
    merged["tables"] = load_grid(grid_spec, only=present).tables if missing else grid.tables
    merged["missing"] = missing
    merged["allowed_absent"] = sorted(allow_absent)
    merged["wall_s"] = sum(pack_seconds(p) for p in merged["packs"])
    return merged


def pack_seconds(pack: dict[str, Any]) -> float:
    """A pack's wall time in its part; a pack its grid command reused from an earlier run (its
    time there only the reading) counts the compile and training time its summary kept."""
    if pack.get("reused"):
        return pack["compile_s"] + pack["train_s"]
    return pack["wall_s"]


def write(merged: dict[str, Any], out: Path, reps: int = stats.REPS) -> None:
    """results.json, tables.md, orderings.md and the grid's figures into `out`."""
    write_text(out / "results.json", json.dumps(merged, indent=1))
    write_text(out / "tables.md", tables_md(merged, merged["tables"], reps=reps))
    write_text(out / "orderings.md", stats.orderings_md(merged, reps=reps))
    plots.grid_figures(merged, merged["tables"], out)


def main(argv: list[str] | None = None) -> int:
    ap = ArgumentParser(prog="python -m kamma_jax.merge", description=__doc__,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("grid", help="the grid the parts belong to: a name in configs/grids/ or a "
                                 "YAML path")
    ap.add_argument("parts", nargs="+", type=Path, help="folders holding a part's results.json, or "
                                                     "a part's results file itself")
    ap.add_argument("--out", required=True, type=Path, help="folder of the merged grid")
    ap.add_argument("--rename", nargs="+", default=[], metavar="OLD=NEW",
                    help="a part's variant name and the grid's variant it is")
    ap.add_argument("--allow-absent", nargs="+", default=[], metavar="FIELD",
                    help="config fields a part's stored config lacks (its code predates them), "
                         "taken as having run at their defaults")
    ap.add_argument("--partial", action="store_true",
                    help="merge although some of the grid's variants are missing")
    ap.add_argument("--reps", type=int, default=stats.REPS, help="bootstrap replications")
    args = ap.parse_args(argv)
    if args.reps <= 0:
        raise UserError(f"--reps must be positive, got {args.reps}")
    if args.out.exists() and not args.out.is_dir():
        raise UserError(f"--out {args.out} is a file; pass a folder")
    args.out.mkdir(parents=True, exist_ok=True)
    merged = merge(args.grid, args.parts, args.out, parse_renames(args.rename), args.partial,
                   tuple(args.allow_absent))
    write(merged, args.out, args.reps)
    print((args.out / "tables.md").read_text())
    print((args.out / "orderings.md").read_text())
    for part in merged["parts"]:
        if part["ignored"]:
            print(f"{part['path']}: not in grid {merged['grid']!r}, left out: "
                  f"{', '.join(part['ignored'])}")
    if merged["missing"]:
        print(f"still missing: {', '.join(merged['missing'])}")
    return 0


if __name__ == "__main__":
    finish(run_command(main))
