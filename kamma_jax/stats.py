"""Seed-level statistics of a grid's results and the thesis's orderings as testable claims.

Per variant: mean ± std over all episodes and seeds, the interquartile mean (IQM) over seeds of
the per-seed mean tracking error with a 95 % stratified-bootstrap interval, the median seed and
the number of collapsed seeds; per claim of SPEC §8 the probability of improvement with its
interval and a verdict by a written rule. Intervals use rliable, imported only when needed so
that `kamma_jax.grid` runs where rliable is not installed:

    python -m kamma_jax.stats RESULTS_DIR     # rewrites tables.md, writes orderings.md
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from kamma_jax import errors

COLLAPSE_FACTOR = 1.5
COLLAPSE_RULE = (f"a seed has collapsed when its mean ramp tracking error exceeds {COLLAPSE_FACTOR:g} x "
                 "the Controller's mean ramp tracking error")
CONFIDENCE = 0.95
REPS = 10_000
"""Bootstrap replications of every interval (rliable's default for aggregates is 50,000)."""
BOOTSTRAP_SEED = 20
VERDICT_RULE = ("P = P(A better than B), seeds drawn at random, ties counted half; 'reproduced' if "
                "the lower bound of its 95 % bootstrap interval exceeds 0.5, 'contradicted' if the "
                "upper bound is below 0.5, else 'inconclusive'")
OFF_CENTRE = 0.25
"""Episodes 'away from 1.5 m/s' have |v_cmd - 1.5| above this (m/s)."""


def have_rliable() -> bool:
    """Whether bootstrap intervals can be computed here."""
    return importlib.util.find_spec("rliable") is not None


@contextlib.contextmanager
def _seeded(seed: int) -> Iterator[None]:
    """rliable's stratified bootstrap draws from NumPy's global generator (it ignores its
    `random_state`): seed it for reproducible intervals and restore it afterwards."""
    saved = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(saved)


def seed_means(values: Any, episodes: np.ndarray | None = None) -> np.ndarray:
    """Per-seed mean of a (seeds, episodes) metric, over all episodes or the boolean subset."""
    v = np.asarray(values, float)
    return (v if episodes is None else v[:, episodes]).mean(axis=1)


def collapse_threshold(controller_te: Any) -> float:
    """Tracking error above which a seed counts as collapsed (see COLLAPSE_RULE)."""
    return COLLAPSE_FACTOR * float(np.mean(np.asarray(controller_te, float)))


def collapsed(per_seed_te: np.ndarray, controller_te: Any) -> np.ndarray:
    """Boolean per seed: has it collapsed (COLLAPSE_RULE)?"""
    return np.asarray(per_seed_te, float) > collapse_threshold(controller_te)


def iqm(per_seed: np.ndarray) -> float:
    """Interquartile mean: the mean of the middle half (scipy's 25 % trimmed mean, which rliable's
    `aggregate_iqm` is; it trims int(n / 4) values from each end, none for fewer than 4 seeds)."""
    from scipy import stats

    return float(stats.trim_mean(np.asarray(per_seed, float), 0.25))


def iqm_interval(per_seed: np.ndarray, reps: int = REPS) -> tuple[float, float, float]:
    """IQM over seeds and its 95 % stratified-bootstrap interval (seeds resampled).

    The IQM commutes with negation, so lower-is-better scores need no sign change here.
    """
    from rliable import library, metrics

    scores = np.asarray(per_seed, float)[:, None]
    with _seeded(BOOTSTRAP_SEED):
        point, ci = library.get_interval_estimates(
            {"x": scores}, lambda s: np.array([metrics.aggregate_iqm(s)]), reps=reps,
            confidence_interval_size=CONFIDENCE)
    return float(point["x"][0]), float(ci["x"][0, 0]), float(ci["x"][1, 0])


def probability_lower(a: np.ndarray, b: np.ndarray, reps: int = REPS) -> tuple[float, float, float]:
    """P(A < B) for one seed of each, ties half, with its 95 % interval (seeds resampled).

    rliable's probability of improvement is P(X > Y); lower is better here, so it gets -A, -B.
    """
    from rliable import library, metrics

    x = -np.asarray(a, float)[:, None]
    y = -np.asarray(b, float)[:, None]
    with _seeded(BOOTSTRAP_SEED):
        point, ci = library.get_interval_estimates(
            {"p": [x, y]}, lambda s, t: np.array([metrics.probability_of_improvement(s, t)]),
            reps=reps, confidence_interval_size=CONFIDENCE)
    return float(point["p"][0]), float(ci["p"][0, 0]), float(ci["p"][1, 0])


def verdict(lo: float, hi: float) -> str:
    """The VERDICT_RULE applied to an interval of P(A better than B)."""
    return "reproduced" if lo > 0.5 else "contradicted" if hi < 0.5 else "inconclusive"


@dataclass(frozen=True)
class SeedStats:
    """One variant's seed-level summary of the ramp tracking error (m/s)."""

    mean: float
    std: float
    iqm: float
    iqm_ci: tuple[float, float] | None
    median_seed: float
    collapsed: int
    seeds: int
    steady_median_seed: float


def seed_stats(row: dict[str, Any], controller_te: Any, intervals: bool, reps: int = REPS) -> SeedStats:
    """Statistics of a variant's row of results.json; `intervals` needs rliable."""
    te = np.asarray(row["tracking_error"], float)
    per_seed = seed_means(te)
    ci = iqm_interval(per_seed, reps)[1:] if intervals else None
    return SeedStats(float(te.mean()), float(te.std()), iqm(per_seed), ci,
                     float(np.median(per_seed)), int(collapsed(per_seed, controller_te).sum()),
                     len(per_seed), float(np.median(seed_means(row["steady_state_error"]))))


@dataclass(frozen=True)
class Claim:
    """'A beats B' on a metric: `better` is 'lower' or 'higher' values of A than of B."""

    name: str
    a: str
    b: str
    metric: str
    better: str = "lower"
    episodes: str = "all"


EPISODE_SUBSETS = {"all": "all ramp episodes",
                   "off-centre": f"the episodes with |v_cmd - 1.5| > {OFF_CENTRE:g} m/s"}
CLAIM_METRICS = {"tracking_error": "per-seed mean tracking error",
                 "smoothness": "per-seed mean smoothness",
                 "collapsed": "per seed 1 if collapsed, else 0",
                 "handover_episode": "per seed the training episode at which p reached its floor "
                                     "(never: later than any)",
                 "handover_final_episode": "per seed the training episode from which p stayed at "
                                           "its floor to the end (never: later than any)",
                 "curriculum_full_episode": "per seed the training episode at which the "
                                            "curriculum reached its full width (never: later "
                                            "than any)"}
HANDOVER_METRICS = ("handover_episode", "handover_final_episode", "curriculum_full_episode")

THESIS_CLAIMS = (
    Claim("2D KA-DDPG beats 1D", "ka-ddpg-2d", "ka-ddpg-1d", "tracking_error"),
    Claim("KAMMA is stable in 4D where 4D KA-DDPG is not: fewer collapsed seeds", "kamma",
          "ka-ddpg-4d", "collapsed"),
    Claim("KAMMA is stable in 4D where 4D KA-DDPG is not: lower tracking error", "kamma",
          "ka-ddpg-4d", "tracking_error"),
    Claim("KAMMA beats KAMMA-IL away from 1.5 m/s", "kamma", "kamma-il", "tracking_error",
          episodes="off-centre"),
    Claim("GV beats BD", "kamma-gv", "kamma-bd", "tracking_error"),
    Claim("FIFO smooths GV", "kamma-gv-fifo", "kamma-gv", "smoothness"),
    Claim("FIFO smooths BD", "kamma-bd-fifo", "kamma-bd", "smoothness"),
)
"""The orderings of SPEC §8 that the thesis reports, as data."""

ADAPTIVE_OPTIONS = {"kamma": ("kamma-sched", "kamma-early", "kamma-q", "kamma-all"),
                    "kamma-gv": ("kamma-gv-sched", "kamma-gv-early", "kamma-gv-cur", "kamma-gv-q",
                                 "kamma-gv-all")}
"""configs/grids/adaptive.yaml's rows: each fixed-clock variant and its adaptive options."""
HANDS_OVER_ON_ITS_OWN = ("-sched", "-early", "-all")
"""The options whose p follows the learner, so that hand-over can come sooner than the clock's."""
WIDENS_ON_ITS_OWN = ("-cur", "-all")
"""The options whose curriculum follows the learner (in the clock rows that have one)."""
CURRICULUM_CLOCKS = ("kamma-gv",)
"""The clock rows with a curriculum (KAMMA 4D trains on its full command range throughout)."""

ADAPTIVE_CLAIMS = tuple(
    claim for clock, options in ADAPTIVE_OPTIONS.items() for option in options for claim in (
        Claim(f"{option} tracks better than the fixed clock", option, clock, "tracking_error"),
        *([Claim(f"{option} hands over for good sooner than the fixed clock", option, clock,
                 "handover_final_episode")] if option.endswith(HANDS_OVER_ON_ITS_OWN) else []),
        *([Claim(f"{option} widens its curriculum sooner than the fixed clock", option, clock,
                 "curriculum_full_episode")]
          if clock in CURRICULUM_CLOCKS and option.endswith(WIDENS_ON_ITS_OWN) else [])))
"""Issue 13's questions to the adaptive grid: does an option track better than its clock row,
does it hand the expert over in fewer episodes (for good, since a triggered p that reached its
floor can rise again; the first arrival is in tables.md's hand-over section), and does a triggered
curriculum reach its full width sooner."""

CLAIMS = THESIS_CLAIMS + ADAPTIVE_CLAIMS
"""Every ordering `orderings_md` judges where a grid holds both of its variants."""


def episode_mask(results: dict[str, Any], subset: str) -> np.ndarray:
    """Boolean mask over the ramp episodes of an EPISODE_SUBSETS key."""
    v = np.asarray(results["commands"], float)
    if subset == "all":
        return np.ones(v.shape, bool)
    if subset == "off-centre":
        return np.abs(v - 1.5) > OFF_CENTRE
    raise ValueError(f"unknown episode subset {subset!r}; allowed: {', '.join(EPISODE_SUBSETS)}")


def claim_scores(results: dict[str, Any], claim: Claim, variant: str) -> np.ndarray:
    """Per-seed scores of one side of a claim."""
    row = results["variants"][variant]
    mask = episode_mask(results, claim.episodes)
    if claim.metric == "collapsed":
        te = seed_means(row["tracking_error"])
        return collapsed(te, results["controller"]["tracking_error"]).astype(float)
    if claim.metric in HANDOVER_METRICS:
        return np.array([np.inf if e is None else e for e in row[claim.metric]], float)
    return seed_means(row[claim.metric], mask)


def judge(results: dict[str, Any], claim: Claim, reps: int = REPS) -> dict[str, Any]:
    """Per-seed scores of both sides, P(A better than B) with its interval, and the verdict."""
    a, b = claim_scores(results, claim, claim.a), claim_scores(results, claim, claim.b)
    if claim.better == "lower":
        p, lo, hi = probability_lower(a, b, reps)
    elif claim.better == "higher":
        p, lo, hi = probability_lower(-a, -b, reps)
    else:
        raise ValueError(f"claim {claim.name!r}: better must be 'lower' or 'higher'")
    return {"a": a, "b": b, "p": p, "ci": (lo, hi), "verdict": verdict(lo, hi)}


def _scores(x: np.ndarray, metric: str) -> str:
    if metric == "collapsed":
        return f"{int(x.sum())}/{len(x)} collapsed"
    if metric in HANDOVER_METRICS:
        return ", ".join("never" if np.isinf(v) else f"{v:.0f}" for v in x)
    return ", ".join(f"{v:.3g}" for v in x)


def seeds_line(results: dict[str, Any]) -> str:
    """'3 seeds per variant [20, 21, 22]', or each variant's count where grid entries differ."""
    counts = {n: len(r["tracking_error"]) for n, r in results["variants"].items()}
    if set(counts.values()) == {len(results["seeds"])}:
        return f"{len(results['seeds'])} seeds per variant {results['seeds']}"
    return "seeds per variant: " + ", ".join(f"{n} {k}" for n, k in counts.items())


def orderings_md(results: dict[str, Any], claims: tuple[Claim, ...] = CLAIMS,
                 reps: int = REPS) -> str:
    """The claims judged on a grid's results, with every rule written out."""
    title = f"# Orderings on the {results['grid']} grid: {seeds_line(results)}"
    held = results["variants"]
    judged = [c for c in claims if c.a in held and c.b in held]
    if not judged:
        return "\n".join([
            title, "",
            f"No ordering applies: each compares two variants, and this grid holds only "
            f"{', '.join(held)}. The orderings: "
            + "; ".join(f"{c.name} ({c.a} against {c.b})" for c in claims) + ".", ""])
    ctrl = results["controller"]["tracking_error"]
    lines = [
        title,
        "",
        "From results.json beside this file (`python -m kamma_jax.stats DIR`); which code and "
        "device produced it is recorded with the run.",
        "",
        f"Each claim 'A beats B' is judged on per-seed scores. {VERDICT_RULE}. The interval is a "
        f"percentile bootstrap ({reps} resamples, seeds of A and B resampled independently; "
        f"rliable's `probability_of_improvement` and `get_interval_estimates`). With n_A and n_B "
        "seeds P is a fraction of only n_A x n_B seed pairs, and with a handful of seeds the "
        "bootstrap understates the uncertainty: read 'reproduced' as 'every seed comparison "
        "agrees', not as significance.",
        "",
        f"Collapse: {COLLAPSE_RULE} (threshold {collapse_threshold(ctrl):.3f} m/s).",
        "",
        "| claim | A | B | metric | episodes | A per seed | B per seed | P(A better) [95 % CI] "
        "| collapsed A, B | verdict |",
        "|" + "---|" * 10,
    ]
    for c in judged:
        j = judge(results, c, reps)
        n_col = [int(collapsed(seed_means(results["variants"][v]["tracking_error"]), ctrl).sum())
                 for v in (c.a, c.b)]
        lines.append(
            f"| {c.name} | {c.a} | {c.b} | {c.metric} ({c.better} is better) | {c.episodes} | "
            f"{_scores(j['a'], c.metric)} | {_scores(j['b'], c.metric)} | {j['p']:.2f} "
            f"[{j['ci'][0]:.2f}, {j['ci'][1]:.2f}] | {n_col[0]}/{len(j['a'])}, "
            f"{n_col[1]}/{len(j['b'])} | **{j['verdict']}** |")
    lines += ["", "Metrics: " + "; ".join(f"{k}: {v}" for k, v in CLAIM_METRICS.items()) + ". "
              "Episodes: " + "; ".join(f"{k}: {v}" for k, v in EPISODE_SUBSETS.items()) + ".", ""]
    return "\n".join(lines)


def _tables_of(results: dict[str, Any]) -> dict[str, list[str]]:
    """The grid's table layout: stored in results.json, else read from the grid file by name."""
    if "tables" in results:
        return results["tables"]
    from kamma_jax.grid import load_grid

    return load_grid(results["grid"], only=list(results["variants"])).tables


def main() -> int:
    ap = errors.ArgumentParser(description=__doc__,
                               formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("results_dir", help="directory holding a grid's results.json")
    ap.add_argument("--reps", type=int, default=REPS, help="bootstrap replications")
    args = ap.parse_args()
    if args.reps <= 0:
        raise errors.UserError(f"--reps must be positive, got {args.reps}")
    if not have_rliable():
        raise errors.UserError("intervals need rliable: pip install -e . (it is a dependency)")
    from kamma_jax.grid import tables_md

    out = Path(args.results_dir)
    if not (out / "results.json").is_file():
        raise errors.UserError(f"{out} holds no results.json; pass the --out directory of a grid run")
    results = json.loads((out / "results.json").read_text())
    (out / "tables.md").write_text(tables_md(results, _tables_of(results), reps=args.reps))
    (out / "orderings.md").write_text(orderings_md(results, reps=args.reps))
    print((out / "orderings.md").read_text())
    return 0


if __name__ == "__main__":
    errors.finish(errors.run_command(main))
