"""Shift tables joined over run directories: one variant's seeds under each shift of physics.

A variant's seeds often sit in several run directories (a grid's packs, later seeds trained in
another call), and its shifts in files written by `--suite` or by single `--set` calls. This
reads every `eval_shift_*.json` (and `eval.json` as the nominal row where no nominal shift
file exists) of the given runs, joins each variant's seeds per shift, and tabulates the ratio of
their mean tracking error to the Controller's under the same shift, the seeds at or below it,
the worst seed, and for each `--compare A B` the probability that A is better (lower) than B
over the seed pairs with its 95 % bootstrap interval (kamma_jax.stats):

    python -m kamma_jax.shift_tables results/gpu-dr-default/runs/pack0-kamma-gv-dr+kamma-dr \\
        results/gpu-dr25/runs/pack0-kamma-gv-dr --compare kamma-gv-dr kamma-dr --out table.md

Two trainings of one variant (the same seeds, another length) are told apart by renaming in one
run only: `--rename-in RUN_DIR kamma=kamma-long`.

A shift is named by its settings: the robustness suite's name where they match one of its
shifts (`--set robot.mass=30` is `mass+20pct` on the 25 kg robot), else the file's own name.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from kamma_jax import config as C
from kamma_jax import stats
from kamma_jax.errors import ArgumentParser, UserError, finish, reading_input, run_command
from kamma_jax.merge import PROTOCOL_RTOL, parse_renames
from kamma_jax.robustness import robustness_suite
from kamma_jax.rundir import RunDir, read_json, write_json, write_text


@dataclass
class Cell:
    """One variant under one shift: its seeds' mean tracking errors and the Controller's."""

    controller: float
    seeds: list[str] = field(default_factory=list)
    errors: list[float] = field(default_factory=list)

    def ratio(self) -> float:
        return float(np.mean(self.errors)) / self.controller

    def at_or_below(self) -> int:
        return int(np.sum(np.asarray(self.errors) <= self.controller))


def settings_key(settings: dict[str, Any]) -> tuple:
    """Settings in a comparable form (sorted, numbers rounded to 1e-6)."""
    def norm(v: Any) -> Any:
        if isinstance(v, list | tuple):
            return tuple(norm(x) for x in v)
        return round(float(v), 6) if isinstance(v, int | float) else v
    return tuple(sorted((k, norm(v)) for k, v in settings.items()))


def suite_names(cfg: C.ExperimentConfig) -> dict[tuple, str]:
    """The robustness suite's shift names by their settings, for the run's robot."""
    return {settings_key(dict(s.settings)): s.name for s in robustness_suite(cfg)}


def run_files(run_dir: Path) -> list[tuple[dict[str, Any], str]]:
    """(evaluation, file name) of a run's shift files, with eval.json as the nominal row where
    no shift file has empty settings."""
    out = []
    for path in sorted(run_dir.glob("eval_shift_*.json")):
        res = read_json(path)
        if res is None:
            raise UserError(f"{path}: not a readable evaluation file")
        out.append((res, path.name))
    if not any(not r["settings"] for r, _ in out):
        res = read_json(RunDir(run_dir).eval)
        if res is not None:
            nominal = {"shift": "nominal", "settings": {}, "labels": res["labels"],
                       "policy": {"tracking_error": res["tracking_error"]},
                       "controller": {"tracking_error": np.mean(res["controller"]["tracking_error"])}}
            out.append((nominal, RunDir(run_dir).eval.name))
    return out


def join(run_dirs: list[str], rename: dict[str, str],
         rename_in: dict[str, dict[str, str]] | None = None,
         ) -> tuple[dict[str, dict[str, Cell]], list[str]]:
    """{shift: {variant: Cell}} over the runs, and the shifts in suite order (others after).

    `rename_in[run_dir]` renames that run's variants only, before `rename` renames everyone's."""
    rename_in = rename_in or {}
    if unknown := sorted(set(rename_in) - set(run_dirs)):
        raise UserError(f"--rename-in {unknown[0]}: not one of the runs given "
                        f"({', '.join(run_dirs)})")
    cells: dict[str, dict[str, Cell]] = {}
    controllers: dict[str, float] = {}
    order: list[str] = []
    for d in run_dirs:
        run_dir = Path(d)
        with reading_input():
            cfg = C.load(RunDir(run_dir).config)
        names = suite_names(cfg)
        order += [n for n in names.values() if n not in order]
        files = run_files(run_dir)
        if not files:
            raise UserError(f"{run_dir}: no eval_shift_*.json or eval.json (python -m "
                            "kamma_jax.evaluate RUN_DIR --suite robustness writes them)")
        for res, name in files:
            shift = names.get(settings_key(res["settings"]), res["shift"])
            ctrl = float(np.mean(res["controller"]["tracking_error"]))
            first = controllers.setdefault(shift, ctrl)
            if abs(first - ctrl) > PROTOCOL_RTOL * first:  # the same shift, rounded otherwise
                raise UserError(f"{run_dir / name}: the Controller's error under {shift} is "
                                f"{ctrl:.4f} m/s, another run's {first:.4f}: not the same shift "
                                "(another robot or ramp)")
            errors = stats.seed_means(res["policy"]["tracking_error"])
            for label, err in zip(res["labels"], errors, strict=True):
                variant = label.rsplit("/seed", 1)[0]
                variant = rename_in.get(d, {}).get(variant, variant)
                variant = rename.get(variant, variant)
                cell = cells.setdefault(shift, {}).setdefault(variant, Cell(first))
                if label in cell.seeds:
                    raise UserError(f"{run_dir / name}: {label} under {shift} is in two of the "
                                    "runs given; give each seed's run once")
                cell.seeds.append(label)
                cell.errors.append(float(err))
    order += sorted(s for s in cells if s not in order)
    return cells, [s for s in order if s in cells]


def compare(cells: dict[str, Cell], a: str, b: str, reps: int) -> str:
    """'P [lo, hi]' of A better than B under one shift, or '-' where one of them is missing."""
    if a not in cells or b not in cells:
        return "-"
    p, lo, hi = stats.probability_lower(np.asarray(cells[a].errors), np.asarray(cells[b].errors),
                                        reps=reps)
    return f"{p:.2f} [{lo:.2f}, {hi:.2f}]"


def table(cells: dict[str, dict[str, Cell]], order: list[str], pairs: list[tuple[str, str]],
          reps: int = stats.REPS) -> str:
    """Markdown: shifts x variants (ratio to the Controller, seeds at or below it / seeds, worst
    seed in m/s), then one P(A better than B) column per pair."""
    variants = sorted({v for row in cells.values() for v in row})
    head = ["shift", "Controller (m/s)", *variants, *(f"P({a} better than {b})" for a, b in pairs)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for shift in order:
        row = cells[shift]
        ctrl = next(iter(row.values())).controller
        texts = [f"{c.ratio():.3f}× ({c.at_or_below()}/{len(c.errors)}; {max(c.errors):.4f})"
                 if (c := row.get(v)) else "-" for v in variants]
        lines.append("| " + " | ".join([shift, f"{ctrl:.4f}", *texts,
                                        *(compare(row, a, b, reps) for a, b in pairs)]) + " |")
    return "\n".join(lines) + "\n"


def payload(cells: dict[str, dict[str, Cell]], order: list[str]) -> dict[str, Any]:
    """The joined numbers, for RUN.json beside the table."""
    return {s: {v: {"controller_tracking_error": c.controller, "seeds": c.seeds,
                    "tracking_error": c.errors, "ratio": c.ratio(),
                    "seeds_at_or_below_controller": c.at_or_below()}
                for v, c in cells[s].items()} for s in order}


def main(argv: list[str] | None = None) -> int:
    ap = ArgumentParser(prog="python -m kamma_jax.shift_tables",
                        description="Join the shift evaluations of several run directories into "
                                    "one table per variant (seeds of a variant joined across runs).")
    ap.add_argument("run_dirs", nargs="+", metavar="RUN_DIR")
    ap.add_argument("--compare", nargs=2, action="append", default=[], metavar=("A", "B"),
                    help="add a column P(A better than B) per shift (needs rliable)")
    ap.add_argument("--rename", nargs="+", default=[], metavar="OLD=NEW",
                    help="report variant OLD as NEW (e.g. project-default=kamma)")
    ap.add_argument("--rename-in", nargs="+", action="append", default=[],
                    metavar="RUN_DIR OLD=NEW", help="rename in one run only, before --rename "
                    "(the same variant trained twice: --rename-in RUN_DIR kamma=kamma-long)")
    ap.add_argument("--out", type=Path, help="write the table to OUT (.md) and its numbers to "
                                             "OUT with .json")
    args = ap.parse_args(argv)
    scoped = {}
    for run_dir, *pairs in args.rename_in:
        if not pairs:
            raise UserError(f"--rename-in {run_dir}: give at least one OLD=NEW after the run")
        if run_dir in scoped:
            raise UserError(f"--rename-in {run_dir}: given twice; put all its OLD=NEW in one")
        scoped[run_dir] = parse_renames(pairs)
    cells, order = join(args.run_dirs, parse_renames(args.rename), scoped)
    known = {v for row in cells.values() for v in row}
    for a, b in args.compare:
        for v in (a, b):
            if v not in known:
                raise UserError(f"--compare {a} {b}: no variant {v!r} in the runs; they hold "
                                f"{', '.join(sorted(known))}")
    md = table(cells, order, [tuple(p) for p in args.compare])
    print(md, end="")
    if args.out:
        write_text(args.out, md)
        write_json(args.out.with_suffix(".json"), payload(cells, order))
        print(f"wrote {args.out} and {args.out.with_suffix('.json')}")
    return 0


if __name__ == "__main__":
    finish(run_command(main))
