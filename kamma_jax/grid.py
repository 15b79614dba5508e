"""Run an experiment grid (a YAML file listing variants), pack agents into as few compiled
programs as their shapes allow, evaluate, and write results.json, tables.md and figures.

    python -m kamma_jax.grid thesis --out results/thesis
    python -m kamma_jax.grid thesis --out /tmp/small --seeds 1 --episodes 200 --variants kamma kamma-il
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from kamma_jax import config as C
from kamma_jax import distributed, stats
from kamma_jax.errors import (
    EXIT_DIVERGED,
    ArgumentParser,
    UserError,
    finish,
    reading_input,
    run_command,
)
from kamma_jax.evaluate import GRADE_ORDER, METRICS, STABILITY_RULE, _jsonable
from kamma_jax.run_logging import history
from kamma_jax.rundir import RunDir, Variant, write_text

CONTROLLER = "controller"


@dataclass(frozen=True)
class Grid:
    """A named list of variants, their seeds, and how they are grouped into tables."""

    name: str
    variants: dict[str, C.ExperimentConfig]
    seeds: tuple[int, ...]
    tables: dict[str, list[str]]
    variant_seeds: dict[str, tuple[int, ...]]

    def seeds_of(self, name: str) -> tuple[int, ...]:
        """A variant's own seeds (a grid entry's `seeds: N`), else the grid's."""
        return self.variant_seeds.get(name, self.seeds)


def grid_path(name_or_path: str) -> Path:
    """`thesis` -> configs/grids/thesis.yaml; a path is taken as it is."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml"):
        return p
    return Path(__file__).resolve().parent.parent / "configs" / "grids" / f"{name_or_path}.yaml"


def _overrides(items: Any, where: str) -> list[str]:
    """A `set:` list of FIELD=VALUE strings; an item may itself be such a list (a YAML alias of
    overrides several rows share, `set: [*shared, agent.gamma=0.97]`), spliced in place."""
    if not isinstance(items, list):
        raise ValueError(f"{where}: 'set' must be a list of FIELD=VALUE strings, got {items!r}")
    out = []
    for item in items:
        for one in item if isinstance(item, list) else [item]:
            if not isinstance(one, str):
                raise ValueError(f"{where}: 'set' items must be FIELD=VALUE strings or lists of "
                                 f"them, got {one!r}")
            out.append(one)
    return out


def load_grid(name_or_path: str, seeds: int | None = None, episodes: int | None = None,
              only: list[str] | None = None, sets: list[str] | None = None,
              first_seed: int | None = None) -> Grid:
    """Read a grid file and apply the command-line reductions (`first_seed` replaces the file's
    `seed:`, e.g. to add seeds to a finished grid); errors name the bad value."""
    path = grid_path(name_or_path)
    if not path.is_file():
        raise FileNotFoundError(f"grid {name_or_path!r}: no file {path}")
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise ValueError(f"grid {path} is not valid YAML: {C.yaml_problem(err)}") from None
    if not isinstance(raw, dict) or not isinstance(raw.get("variants"), dict):
        raise ValueError(f"grid {path} must be a mapping with a 'variants' mapping of name: "
                         "config path")
    unknown = set(raw) - {"name", "seeds", "seed", "set", "variants", "tables"}
    if unknown:
        raise ValueError(f"grid {path}: unknown keys {sorted(unknown)}")
    root = path.resolve().parent.parent.parent
    n_seeds = seeds if seeds is not None else int(raw.get("seeds", 5))
    if n_seeds <= 0:
        raise ValueError(f"--seeds must be positive, got {n_seeds}")
    first = first_seed if first_seed is not None else int(raw.get("seed", 20))
    if first < 0:
        raise ValueError(f"--first-seed must be >= 0, got {first}")
    names = list(raw["variants"])
    if only:
        missing = sorted(set(only) - set(names))
        if missing:
            raise ValueError(f"--variants: unknown {missing}; the grid has {', '.join(names)}")
        names = [n for n in names if n in only]
    variants, variant_seeds = {}, {}
    common = _overrides(raw.get("set", []), f"grid {path}")
    for n in names:
        entry = raw["variants"][n]
        if isinstance(entry, str):
            entry = {"config": entry}
        if not isinstance(entry, dict) or set(entry) - {"config", "set", "seeds"} or (
                "config" not in entry):
            raise ValueError(f"grid {path}: variant {n!r} must be a config path or a mapping with "
                             f"'config' and optional 'set' and 'seeds', got {entry!r}")
        if "seeds" in entry and seeds is None:
            own_n = entry["seeds"]
            if not isinstance(own_n, int) or isinstance(own_n, bool) or own_n <= 0:
                raise ValueError(f"grid {path}: variant {n!r} seeds must be a positive integer, "
                                 f"got {own_n!r}")
            variant_seeds[n] = tuple(range(first, first + own_n))
        cfg_path = Path(entry["config"])
        cfg_path = cfg_path if cfg_path.is_absolute() else root / cfg_path
        own = _overrides(entry.get("set", []), f"grid {path}: variant {n!r}")
        variants[n] = C.override(C.load(cfg_path), common + own + (sets or [])
                                 + ([f"train.episodes={episodes}"] if episodes is not None else [])
                                 + [f"name={n}"])
    tables = {t: [v for v in vs if v in variants or v == CONTROLLER]
              for t, vs in raw.get("tables", {"all": names}).items()}
    # A table of the Controller alone, or of rows all in an earlier one, says nothing new.
    kept: dict[str, list[str]] = {}
    for t, vs in tables.items():
        if any(v != CONTROLLER for v in vs) and not any(set(vs) <= set(k) for k in kept.values()):
            kept[t] = vs
    return Grid(raw.get("name", path.stem), variants, tuple(range(first, first + n_seeds)), kept,
                variant_seeds)


def packs(grid: Grid, max_agents: int | None) -> list[list[str]]:
    """Variant names grouped so each group shares one compiled program (and fits max_agents)."""
    from kamma_jax.packs import shape_key

    groups: dict[Any, list[str]] = {}
    for name, cfg in grid.variants.items():
        groups.setdefault(shape_key(cfg), []).append(name)
    out = []
    for group in groups.values():
        current, agents = [], 0
        for name in group:
            n = len(grid.seeds_of(name))
            if current and max_agents and agents + n > max_agents:
                out.append(current)
                current, agents = [], 0
            current.append(name)
            agents += n
        out.append(current)
    return out


def run_grid(grid: Grid, out: Path, max_agents: int | None = None, overwrite: bool = False,
             progress: bool = True, command: str | None = None) -> dict[str, Any]:
    """Train and evaluate every variant; write results.json, tables.md and figures to `out`.

    A pack whose run directory already exists under `out` is continued (finished ones are only
    read), so re-running the same grid into its `out` finishes what an interruption left;
    `overwrite` trains everything again. `command` is what a stop message tells the user to run.
    """
    from kamma_jax import plots, runner

    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out} is a file; pass a folder")
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    results: dict[str, Any] = {"grid": grid.name, "seeds": list(grid.seeds), "variants": {},
                               "packs": [], "stability_rule": STABILITY_RULE,
                               "tables": grid.tables}
    for i, names in enumerate(packs(grid, max_agents)):
        run_dir = out / "runs" / f"pack{i}-{'+'.join(names)}"
        variants = [Variant(n, grid.variants[n], grid.seeds_of(n)) for n in names]
        t_pack = time.perf_counter()
        summary = runner.train(variants, run_dir, resume=RunDir(run_dir).is_run() and not overwrite,
                               overwrite=overwrite, progress=progress,
                               resume_command=command or "the same grid command again")
        ev = json.loads(RunDir(run_dir).eval.read_text())
        results["packs"].append({"variants": names, "agents": summary["agents"],
                                 "compile_s": summary["compile_s"],
                                 "train_s": summary["train_s"],
                                 "wall_s": time.perf_counter() - t_pack,
                                 "env_steps_per_s": summary["env_steps_per_s"],
                                 "reused": summary.get("reused", False),
                                 "trained_on": summary.get("device"),
                                 "run_dir": str(run_dir.relative_to(out))})
        results["commands"] = ev["commands"]
        results["full_torque_bound"] = ev["full_torque_bound"]
        results["controller"] = {k: v[0] for k, v in ev["controller"].items()}
        hist = history(run_dir / "metrics.csv", len(ev["labels"]))
        for n in names:
            idx = [j for j, lab in enumerate(ev["labels"]) if lab.split("/")[0] == n]
            q = [hist[j]["q_mean"][np.isfinite(hist[j]["q_mean"])] for j in idx]
            grades = [ev["stability"]["per_seed"][j] for j in idx]
            floor = p_floor(grid.variants[n])
            results["variants"][n] = {
                "config": C.to_dict(grid.variants[n]), "run_dir": str(run_dir.relative_to(out)),
                "seeds": list(grid.seeds_of(n)),
                "agents": idx, **{k: [ev[k][j] for j in idx] for k in METRICS},
                "convergence_episode": [ev["convergence_episode"][j] for j in idx],
                "q_mean_range": [[float(x.min()), float(x.max())] if x.size else None for x in q],
                "q_mean_final": [float(x[-1]) if x.size else None for x in q],
                **{k: [first_episode(hist[j], k) for j in idx] for k in HANDOVER_KEYS},
                FINAL_HANDOVER_KEY: [final_handover_episode(hist[j], floor) for j in idx],
                "stability": {"per_seed": grades,
                              "grade": max(grades, key=GRADE_ORDER.index)}}
    results["wall_s"] = time.perf_counter() - t0
    results["device"] = device_summary()  # this process's; a reused pack's is its "trained_on"
    keep_earlier_times(results, out / "results.json")
    if distributed.primary():  # every process holds the same results: one writes them
        write_text(out / "results.json", json.dumps(_jsonable(results), indent=1))
        write_text(out / "tables.md", tables_md(results, grid.tables))
        plots.grid_figures(results, grid.tables, out)
    return results


def keep_earlier_times(results: dict[str, Any], earlier_path: Path) -> None:
    """Where `earlier_path` (the results.json this grid wrote before) exists: a reused pack keeps
    the wall time its earlier entry holds, and where every pack was reused (only the tables made
    again) the grid keeps its earlier wall time and device, those of the process that trained."""
    if not earlier_path.is_file():
        return
    earlier = json.loads(earlier_path.read_text())
    walls = {p.get("run_dir"): p.get("wall_s") for p in earlier.get("packs", [])}
    for p in results["packs"]:
        if p["reused"] and walls.get(p["run_dir"]) is not None:
            p["wall_s"] = walls[p["run_dir"]]
    if all(p["reused"] for p in results["packs"]):
        results.update({k: earlier[k] for k in ("wall_s", "device") if k in earlier})


HANDOVER_KEYS = ("handover_episode", "curriculum_full_episode")
"""Per seed in results.json: the first training episode at which p reached its floor (the
expert's first hand-over; for good: FINAL_HANDOVER_KEY) and the curriculum its full width;
None: never (docs/adaptive.md)."""


FINAL_HANDOVER_KEY = "handover_final_episode"
"""Per seed in results.json: the training episode from which p stayed at its floor to the end
(None: above it at the end). A performance-triggered p can reach its floor and rise again when
the learner falls behind, so this, not the first arrival, is when the expert left for good."""


def p_floor(cfg: C.ExperimentConfig) -> float:
    """The p at which a variant's expert counts as handed over (`schedules.floor`)."""
    from kamma_jax import schedules
    return float(schedules.floor(schedules.Schedule.from_config(cfg.schedule)))


def final_handover_episode(hist: dict[str, np.ndarray], floor: float) -> int | None:
    """Training episodes done at the end of the last chunk whose closing p was above `floor` (0:
    never above; None: above at the end, or p not logged). Chunk ends only: a rise and return
    inside one chunk is not seen."""
    from kamma_jax.handover import FLOOR_TOLERANCE
    p, episodes = hist.get("expert_weight_end"), hist.get("episodes")
    if p is None or episodes is None or not p.size:
        return None
    above = np.flatnonzero(p > floor + FLOOR_TOLERANCE)
    if not above.size:
        return 0
    return None if above[-1] == p.size - 1 else int(episodes[above[-1]])


def first_episode(hist: dict[str, np.ndarray], key: str) -> int | None:
    """The episode a run's last metrics row records under `key`; None if never reached (-1) or
    not logged (runs from before issue 13)."""
    values = hist.get(key)
    if values is None or not values.size or not values[-1] >= 0:
        return None
    return int(values[-1])


def learner_rows(results: dict[str, Any],
                 tables: dict[str, list[str]]) -> Iterator[tuple[str, dict[str, Any]]]:
    """Each learning variant the tables name, once and in table order (a grid's tables share
    rows such as its baseline), with its results; the Controller has no training to report."""
    for n in dict.fromkeys(n for names in tables.values() for n in names):
        if n != CONTROLLER and n in results["variants"]:
            yield n, results["variants"][n]


COMMAND_GAP = 0.05
"""m/s: a seed more than this behind the Controller at any one ramp command does not hold that
command, whatever its ramp mean (a policy that cannot hold low speeds can still average below the
Controller by beating it at high ones)."""

ROUGH_RATIO = 10.0
"""A seed is rough when its mean smoothness (squared torque change per step) exceeds this many
times the Controller's: its torque alternates between steps, which a ramp mean does not show
(results/gpu-long: one KAMMA 4D seed at 370x, tracking below the Controller)."""


def command_gap_md(results: dict[str, Any], tables: dict[str, list[str]]) -> str:
    """Per variant, each seed's largest excess over the Controller's tracking error at any one
    ramp command: the median seed's, the worst seed's with its command, and how many seeds are
    more than COMMAND_GAP behind somewhere; and how many seeds are rough (ROUGH_RATIO)."""
    ctrl = np.asarray(results["controller"]["tracking_error"], float)
    ctrl_smooth = np.mean(results["controller"]["smoothness"])
    commands = np.asarray(results["commands"], float)
    lines = ["## Every command", "", "Per seed, the largest excess of its tracking error over the "
             "Controller's at any one ramp command (m/s; negative: better at every command), at "
             "the median seed and at the worst, with the worst seed's command; 'behind': seeds "
             f"more than {COMMAND_GAP:g} m/s behind the Controller at some command (a ramp mean "
             "below the Controller's can hide a command the policy does not hold); 'rough': seeds "
             f"whose mean smoothness exceeds {ROUGH_RATIO:g}× the Controller's, with the roughest "
             "seed's ratio (a torque that alternates between steps).", "",
             "| Method | Largest gap, median seed | Largest gap, worst seed (command) | Behind | "
             "Rough (roughest) |", "|---|---|---|---|---|"]
    for n, r in learner_rows(results, tables):
        gap = np.asarray(r["tracking_error"], float) - ctrl
        worst = np.unravel_index(np.argmax(gap), gap.shape)
        per_seed = gap.max(axis=1)
        rough = np.asarray(r["smoothness"], float).mean(axis=1) / ctrl_smooth
        lines.append(f"| {n} | {np.median(per_seed):+.3f} | {gap[worst]:+.3f} "
                     f"({commands[worst[1]]:.2f} m/s) | "
                     f"{int((per_seed > COMMAND_GAP).sum())}/{len(per_seed)} | "
                     f"{int((rough > ROUGH_RATIO).sum())}/{len(rough)} ({rough.max():.3g}×) |")
    return "\n".join(lines + [""])


def handover_md(results: dict[str, Any], tables: dict[str, list[str]]) -> str:
    """Per table, how many seeds handed the expert over and reached the full curriculum, and
    at which training episode (median over the seeds that did)."""
    lines = ["## Hand-over", "", "Seeds whose p reached its floor (expert handed over), whose p "
             "stayed there from some episode to the end (handed over for good: a triggered p can "
             "rise again when the learner falls behind; seen at chunk ends), and whose curriculum "
             "reached its full width, each with the median training episode at which they did "
             "(— none did).", "",
             "| Method | Handed over | Episode (median) | For good | From episode (median) "
             "| Full curriculum | Episode (median) |",
             "|---|---|---|---|---|---|---|"]
    for n, r in learner_rows(results, tables):
        if HANDOVER_KEYS[0] not in r:
            continue
        cells = []
        for k in (HANDOVER_KEYS[0], FINAL_HANDOVER_KEY, HANDOVER_KEYS[1]):
            eps = [e for e in r.get(k, ()) if e is not None]
            cells += [f"{len(eps)}/{len(r[k])}" if k in r else "—",
                      f"{np.median(eps):.0f}" if eps else "—"]
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    return "\n".join(lines + [""])


def critic_md(results: dict[str, Any], tables: dict[str, list[str]]) -> str:
    """Per variant, the critics' mean Q over training against the largest return a policy can
    earn, bonus / (1 − γ) (every other reward term is a penalty): a critic above it diverged."""
    lines = ["## Critic Q", "", "Mean Q of the sampled batch (reward units), per seed: its value "
             "at the last update and its lowest and highest over training; 'above bound': seeds "
             "whose Q ever exceeded the largest possible return bonus / (1 − γ).", "",
             "| Method | Final Q, median seed | Final Q, min … max | Q over training, min … max | "
             "Bound | Above bound |", "|---|---|---|---|---|---|"]
    for n, r in learner_rows(results, tables):
        rng = [x for x in r.get("q_mean_range", []) if x is not None]
        final = [x for x in r.get("q_mean_final", []) if x is not None]
        if not rng:
            continue
        gamma = r["config"]["agent"]["gamma"]
        bound = r["config"]["task"]["bonus"] / (1 - gamma) if gamma < 1 else np.inf  # γ 1: unbounded
        above = sum(hi > bound for _, hi in rng)
        lines.append(f"| {n} | {np.median(final):.4g} | {min(final):.4g} … {max(final):.4g} | "
                     f"{min(lo for lo, _ in rng):.4g} … {max(hi for _, hi in rng):.4g} | "
                     f"{bound:.4g} | {above}/{len(rng)} |")
    return "\n".join(lines + [""])


def device_summary() -> dict[str, Any]:
    """This process's first device and its peak memory so far (None where the backend keeps no
    statistics); other processes' devices cannot be asked."""
    import jax

    dev = jax.local_devices()[0]
    memory = dev.memory_stats() or {}
    peak = memory.get("peak_bytes_in_use")
    return {"device": f"{dev.platform}:{dev.device_kind}", "count": jax.device_count(),
            "peak_memory_gib": peak / 2**30 if peak else None}


def _row(name: str, r: dict[str, Any], bound: np.ndarray, ctrl: np.ndarray, intervals: bool,
         reps: int) -> str:
    """One table line; a row without `stability` is the deterministic Controller (one 'seed')."""
    st = stats.seed_stats(r, ctrl, intervals, reps)
    sm = np.asarray(r["smoothness"], float)
    ss = np.asarray(r["steady_state_error"], float)
    conv = [c for c in r.get("convergence_episode", []) if c is not None]
    conv_s = f"{np.mean(conv):.0f}" if conv else "—"
    if len(conv) < len(r.get("convergence_episode", [])):
        conv_s += f" ({len(r['convergence_episode']) - len(conv)} n/c)"
    controller = "stability" not in r
    ci = f" [{st.iqm_ci[0]:.3f}, {st.iqm_ci[1]:.3f}]" if st.iqm_ci and not controller else ""
    col = "—" if controller else f"{st.collapsed}/{st.seeds}"
    return (f"| {name} | {st.mean:.3f} ± {st.std:.3f} | {st.iqm:.3f}{ci} | {st.median_seed:.3f} | "
            f"{col} | {sm.mean():.3g} ± {sm.std():.3g} | {conv_s} | "
            f"{r.get('stability', {}).get('grade', '—')} | {st.mean / bound.mean():.2f} | "
            f"{st.mean / ctrl.mean():.2f} | {ss.mean():.3f} | {st.steady_median_seed:.3f} |")


TABLE_HEADER = ("| Method | Tracking error (m/s) | IQM [95 % CI] | Median seed | Collapsed | Smoothness | "
                "Convergence episode | Stability | TE/bound | TE/Ctrl | Steady-state error (m/s) | "
                "Steady-state, median seed |")


def tables_md(results: dict[str, Any], tables: dict[str, list[str]], reps: int = stats.REPS,
              intervals: bool | None = None) -> str:
    """Tables in the thesis's format plus seed statistics and ratios to the bound and the Controller.

    Bootstrap intervals need rliable (`intervals=None`: where it is installed); without it the
    IQM column has no interval and `python -m kamma_jax.stats` adds them later.
    """
    intervals = stats.have_rliable() if intervals is None else intervals
    bound = np.asarray(results["full_torque_bound"], float)
    ctrl_row = results["controller"]
    ctrl = np.asarray(ctrl_row["tracking_error"], float)
    ci_note = (f"95 % stratified-bootstrap interval over seeds ({reps} resamples, rliable)" if intervals
               else "no interval: rliable is not installed here; `python -m kamma_jax.stats DIR` adds it")
    lines = [f"# {results['grid']} grid: {stats.seeds_line(results)}", "",
             "Tracking error (m/s) and smoothness are mean ± std over all ramp episodes of all "
             "seeds. IQM: interquartile mean over seeds of the per-seed mean tracking error (with "
             f"fewer than 4 seeds it trims nothing and equals the mean), {ci_note}. Median seed: "
             "median over seeds of the per-seed mean tracking error. Collapsed: "
             f"{stats.COLLAPSE_RULE} ({stats.collapse_threshold(ctrl):.3f} m/s). TE/bound and "
             "TE/Ctrl divide the mean tracking error by the full-torque bound's "
             f"mean ({bound.mean():.3f} m/s) and the Controller's ({ctrl.mean():.3f} m/s). "
             "Steady-state error: mean over the last 3 s, averaged over all episodes, and its "
             "per-seed mean at the median seed. Convergence episode: mean over seeds (n/c = not "
             f"converged). Stability: {results['stability_rule']}", ""]
    for table, names in tables.items():
        lines += [f"## Table {table}", "", TABLE_HEADER, "|" + "---|" * 12]
        for n in names:
            if n == CONTROLLER:
                row = {k: [v] for k, v in ctrl_row.items()}
                lines.append(_row("Controller", row, bound, ctrl, False, reps))
            else:
                lines.append(_row(n, results["variants"][n], bound, ctrl, intervals, reps))
        lines.append("")
    lines.append(command_gap_md(results, tables))
    if any(HANDOVER_KEYS[0] in r for r in results["variants"].values()):
        lines.append(handover_md(results, tables))
    if any(r.get("q_mean_range") for r in results["variants"].values()):
        lines.append(critic_md(results, tables))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = ArgumentParser(prog="python -m kamma_jax.grid", description=__doc__,
                        epilog="Phase lines and progress bars read as in train.py --help.\n"
                               "Exit status: 0 done, 1 a pack diverged, 2 a bad value or an --out "
                               "holding\nother runs (one line says which), 130 stopped: run the "
                               "same command again to continue.",
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("grid", help="grid name in configs/grids/ or a YAML path")
    ap.add_argument("--out", required=True, help="output directory")
    ap.add_argument("--seeds", type=int, help="seeds per variant (default: the grid's)")
    ap.add_argument("--first-seed", type=int,
                    help="seeds start here instead of at the grid's `seed:` (e.g. 25 adds seeds "
                         "25.. to a grid whose seeds 20..24 are done)")
    ap.add_argument("--episodes", type=int, help="training episodes per agent")
    ap.add_argument("--variants", nargs="+", help="only these variants")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                    help="override a config field in every variant")
    ap.add_argument("--max-agents", type=int, help="most agents in one compiled program")
    ap.add_argument("--overwrite", action="store_true",
                    help="train everything again (default: continue the runs already in --out and "
                         "reuse the finished ones)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bars")
    distributed.add_flags(ap)
    args = ap.parse_args(argv)
    distributed.initialize(args)
    if args.max_agents is not None and args.max_agents <= 0:
        raise UserError(f"--max-agents must be positive, got {args.max_agents}")
    with reading_input():
        grid = load_grid(args.grid, args.seeds, args.episodes, args.variants, args.set,
                         args.first_seed)
    again = [a for a in (sys.argv[1:] if argv is None else argv) if a != "--overwrite"]
    from kamma_jax.runner import DivergenceError

    try:
        res = run_grid(grid, Path(args.out), args.max_agents, args.overwrite,
                       not args.no_progress, shlex.join(["python", "-m", "kamma_jax.grid", *again]))
    except DivergenceError as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_DIVERGED
    if not distributed.primary():  # the same results: process 0 prints them
        return 0
    print((Path(args.out) / "tables.md").read_text())
    print(f"grid wall time {res['wall_s']:.1f} s; packs: " + "; ".join(
        f"{'+'.join(p['variants'])}: {p['agents']} agents, compile {p['compile_s']:.1f} s, "
        f"train {p['train_s']:.1f} s" + _reuse_note(p) for p in res["packs"]))
    return 0


def _reuse_note(pack: dict[str, Any]) -> str:
    """What the summary line says of a pack trained by an earlier grid command."""
    if not pack.get("reused"):
        return ""
    return f" (trained earlier on {pack.get('trained_on') or 'an unrecorded device'}, reused)"


if __name__ == "__main__":
    finish(run_command(main))
