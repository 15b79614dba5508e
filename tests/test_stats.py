"""Seed statistics and claim verdicts on hand-made numbers, and on the 3-seed thesis results
(results/thesis/results.json of 2026-12-13, kept in tests/data since its 10-seed re-run)."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from kamma_jax import grid, stats
from kamma_jax.grid import tables_md

ROOT = Path(__file__).resolve().parent.parent
THESIS = ROOT / "tests" / "data" / "thesis_3seeds_results.json"
REPS = 300


def test_iqm_is_the_mean_of_the_middle_half():
    # 1..8: drop 1, 2 and 7, 8; (3 + 4 + 5 + 6) / 4 = 4.5, whatever the order.
    x = np.array([8, 3, 1, 6, 2, 7, 5, 4], float)
    assert stats.iqm(x) == pytest.approx(4.5)
    point, lo, hi = stats.iqm_interval(x, REPS)
    assert point == pytest.approx(4.5) and 1 <= lo < 4.5 < hi <= 8
    # An outlier seed moves the mean (17.0 / 8 + ...) but not the IQM.
    assert stats.iqm(np.array([1, 2, 3, 4, 5, 6, 7, 800.0])) == pytest.approx(4.5)
    # Three seeds trim nothing: the IQM is their mean; equal seeds leave no interval.
    assert stats.iqm(np.array([0.3, 0.5, 1.0])) == pytest.approx(0.6)
    assert stats.iqm_interval(np.full(3, 0.4), REPS) == pytest.approx((0.4, 0.4, 0.4))


def test_probability_of_lower_error():
    low, high = np.array([0.1, 0.2, 0.3]), np.array([0.4, 0.5, 0.6])
    assert stats.probability_lower(low, high, REPS) == pytest.approx((1.0, 1.0, 1.0))
    assert stats.probability_lower(high, low, REPS) == pytest.approx((0.0, 0.0, 0.0))
    p, lo, hi = stats.probability_lower(low, low, REPS)
    assert p == 0.5 and lo < 0.5 < hi
    # Pairs of [1, 3] against [2, 4]: 1<2, 1<4, 3>2, 3<4: 3 of 4.
    assert stats.probability_lower(np.array([1.0, 3]), np.array([2.0, 4]), REPS)[0] == 0.75
    # A tie counts half: [1, 1] against [1, 2] gives (0.5 + 1 + 0.5 + 1) / 4.
    assert stats.probability_lower(np.array([1.0, 1]), np.array([1.0, 2]), REPS)[0] == 0.75


def test_intervals_are_reproducible_and_leave_numpy_alone():
    np.random.seed(7)
    before = np.random.get_state()[1].copy()
    x = np.array([0.3, 0.6, 0.2, 0.9])
    assert stats.iqm_interval(x, REPS) == stats.iqm_interval(x, REPS)
    np.testing.assert_array_equal(np.random.get_state()[1], before)


def test_collapse_rule_and_verdict_rule():
    # Controller mean 0.3, threshold 1.5 x 0.3 = 0.45.
    assert stats.collapse_threshold([0.2, 0.4]) == pytest.approx(0.45)
    np.testing.assert_array_equal(stats.collapsed(np.array([0.44, 0.46, 0.9]), [0.2, 0.4]),
                                  [False, True, True])
    assert "1.5 x the Controller's mean ramp tracking error" in stats.COLLAPSE_RULE
    assert stats.verdict(0.6, 0.9) == "reproduced"
    assert stats.verdict(0.1, 0.4) == "contradicted"
    assert stats.verdict(0.4, 0.6) == stats.verdict(0.5, 0.9) == "inconclusive"


def test_off_centre_episodes():
    results = {"commands": np.linspace(1.0, 2.0, 50)}
    mask = stats.episode_mask(results, "off-centre")
    # v_i = 1 + i / 49 is below 1.25 for i <= 12 and above 1.75 for i >= 37: 13 + 13.
    assert mask.sum() == 26 and mask[:13].all() and not mask[13:37].any() and mask[37:].all()
    with pytest.raises(ValueError, match="off-centre"):
        stats.episode_mask(results, "centre")


def made_up_results() -> dict:
    """Two variants of two seeds over 4 commands; A tracks better only off-centre."""
    commands = [1.0, 1.5, 1.5, 2.0]
    a = [[0.1, 0.9, 0.9, 0.1], [0.2, 0.8, 0.8, 0.2]]
    b = [[0.3, 0.1, 0.1, 0.3], [0.35, 0.15, 0.15, 0.35]]
    row = lambda te: {"tracking_error": te, "smoothness": te, "steady_state_error": te}  # noqa: E731
    return {"grid": "made-up", "seeds": [1, 2], "commands": commands,
            "controller": {"tracking_error": [0.2, 0.2, 0.2, 0.2]},
            "variants": {"a": row(a), "b": row(b)}}


def test_claims_on_made_up_results():
    res = made_up_results()
    off = stats.judge(res, stats.Claim("a off-centre", "a", "b", "tracking_error",
                                       episodes="off-centre"), REPS)
    # Off-centre (1.0 and 2.0 only): a 0.1, 0.2 against b 0.3, 0.35.
    np.testing.assert_allclose(off["a"], [0.1, 0.2])
    assert off["p"] == 1.0 and off["verdict"] == "reproduced"
    overall = stats.judge(res, stats.Claim("a overall", "a", "b", "tracking_error"), REPS)
    # All episodes: a 0.5, 0.5 against b 0.2, 0.25.
    assert overall["p"] == 0.0 and overall["verdict"] == "contradicted"
    higher = stats.judge(res, stats.Claim("a higher", "a", "b", "tracking_error", "higher"), REPS)
    assert higher["p"] == 1.0
    # Threshold 1.5 x 0.2 = 0.3: both a seeds (0.5) have collapsed, neither b seed (0.2, 0.25).
    col = stats.judge(res, stats.Claim("fewer collapses", "a", "b", "collapsed"), REPS)
    np.testing.assert_array_equal(col["a"], [1, 1])
    np.testing.assert_array_equal(col["b"], [0, 0])
    assert col["p"] == 0.0


def test_seed_counts_in_headers():
    res = made_up_results()
    assert stats.seeds_line(res) == "2 seeds per variant [1, 2]"
    res["variants"]["b"]["tracking_error"] = res["variants"]["b"]["tracking_error"] * 2  # 4 seeds
    assert stats.seeds_line(res) == "seeds per variant: a 2, b 4"


@pytest.fixture(scope="module")
def thesis() -> dict:
    return json.loads(THESIS.read_text())


# Per-seed mean ramp tracking errors in that file (seeds 20, 21, 22) against
# 1.5 x the Controller's 0.3665 = 0.550 m/s:
#   ka-ddpg-1d 0.525 0.346 0.803 -> 1;  ka-ddpg-2d 0.715 1.500 0.803 -> 3;
#   ka-ddpg-4d 0.482 0.714 0.714 -> 2;  kamma 0.357 0.714 0.803 -> 2;  kamma-il 0.714 0.349 0.366 -> 1;
#   kamma-gv 0.714 0.351 0.715 -> 2;  kamma-bd 0.714 0.476 0.373 -> 1;
#   kamma-gv-fifo 0.632 1.086 0.714 -> 3;  kamma-bd-fifo 0.632 0.416 0.714 -> 2.
THESIS_COLLAPSED = {"ka-ddpg-1d": 1, "ka-ddpg-2d": 3, "ka-ddpg-4d": 2, "kamma": 2, "kamma-il": 1,
                    "kamma-gv": 2, "kamma-bd": 1, "kamma-gv-fifo": 3, "kamma-bd-fifo": 2}


def thesis_tables() -> dict[str, list[str]]:
    return {"5.1": ["ka-ddpg-1d", "ka-ddpg-2d", "ka-ddpg-4d"], "5.2": ["kamma", "kamma-il", "controller"],
            "5.3": ["kamma-gv", "kamma-bd", "kamma-gv-fifo", "kamma-bd-fifo"]}


def cells(md: str, name: str) -> list[str]:
    line = next(x for x in md.splitlines() if x.startswith(f"| {name} |"))
    return [c.strip() for c in line.strip("|").split("|")]


def test_thesis_tables_with_intervals(thesis):
    md = tables_md(thesis, thesis_tables(), reps=REPS, intervals=True)
    assert "3 seeds per variant [20, 21, 22]" in md and stats.COLLAPSE_RULE in md and "(0.550 m/s)" in md
    for name, n in THESIS_COLLAPSED.items():
        row = cells(md, name)
        assert len(row) == 12 and row[4] == f"{n}/3", name
    # kamma: mean of its three seeds (0.357 + 0.714 + 0.803) / 3 = 0.625, median seed 0.714; with
    # 3 seeds the percentile interval runs from the smallest to the largest seed.
    kamma = cells(md, "kamma")
    assert kamma[2] == "0.625 [0.357, 0.803]" and kamma[3] == "0.714"
    assert cells(md, "Controller")[4] == "—"


def test_thesis_tables_without_rliable(thesis, monkeypatch):
    monkeypatch.setitem(sys.modules, "rliable", None)
    assert not stats.have_rliable()
    md = tables_md(thesis, thesis_tables())
    assert "rliable is not installed" in md
    assert cells(md, "kamma")[2] == "0.625" and cells(md, "ka-ddpg-2d")[4] == "3/3"


def test_critic_table_flags_q_above_the_largest_return():
    # γ 0.99, bonus 0.2: no return exceeds 0.2 / 0.01 = 20; the second seed's critic reached 30.
    cfg = {"agent": {"gamma": 0.99}, "task": {"bonus": 0.2}}
    results = {"variants": {"kamma": {"config": cfg, "q_mean_range": [[-150.0, -10.0], [-5.0, 30.0]],
                                      "q_mean_final": [-140.0, 25.0]}}}
    md = grid.critic_md(results, {"t": ["kamma", "controller"], "u": ["kamma"]})
    assert cells(md, "kamma") == ["kamma", "-57.5", "-140 … 25", "-150 … 30", "20", "1/2"]
    # A variant in two tables (a grid's shared baseline) gets one row.
    assert sum(line.startswith("| kamma |") for line in md.splitlines()) == 1
    # γ = 1 (allowed: an undiscounted task) leaves the return unbounded: no seed is flagged.
    cfg["agent"]["gamma"] = 1.0
    assert cells(grid.critic_md(results, {"t": ["kamma"]}), "kamma")[4:] == ["inf", "0/2"]


def test_command_table_finds_a_seed_that_does_not_hold_one_command():
    # Controller 0.10, 0.20, 0.30 m/s at 1, 1.5, 2 m/s. Seed a: 0.20, 0.15, 0.25, a mean of 0.20
    # (the Controller's) but 0.10 behind at 1 m/s; seed b: 0.12, 0.21, 0.28, at most 0.02 behind.
    # Largest gaps 0.10 and 0.02: median 0.06, worst 0.10 at 1 m/s, one seed over 0.05.
    # Smoothness: Controller mean 0.02; seed a 0.02 (1x), seed b mean 0.5 (25x): one rough seed.
    results = {"commands": [1.0, 1.5, 2.0],
               "controller": {"tracking_error": [0.1, 0.2, 0.3], "smoothness": [0.01, 0.02, 0.03]},
               "variants": {"kamma": {"tracking_error": [[0.2, 0.15, 0.25], [0.12, 0.21, 0.28]],
                                      "smoothness": [[0.02, 0.02, 0.02], [0.1, 0.5, 0.9]]}}}
    md = grid.command_gap_md(results, {"t": ["kamma", "controller"]})
    assert cells(md, "kamma") == ["kamma", "+0.060", "+0.100 (1.00 m/s)", "1/2", "1/2 (25×)"]
    # 9.5 times the Controller's is not yet rough.
    results["variants"]["kamma"]["smoothness"][1] = [0.19, 0.19, 0.19]
    assert cells(grid.command_gap_md(results, {"t": ["kamma"]}), "kamma")[4] == "0/2 (9.5×)"


def test_cli_writes_tables_and_orderings(tmp_path, monkeypatch):
    shutil.copy(THESIS, tmp_path / "results.json")
    monkeypatch.setattr(sys, "argv", ["stats", str(tmp_path), "--reps", "100"])
    stats.main()
    orderings = (tmp_path / "orderings.md").read_text()
    assert "3 seeds per variant" in orderings and stats.VERDICT_RULE in orderings
    names = [c.name for c in stats.THESIS_CLAIMS]
    rows = [x for x in orderings.splitlines() if x.startswith("| ") and x.split("|")[1].strip() in names]
    assert len(rows) == len(names)
    assert all(any(v in r for v in ("reproduced", "contradicted", "inconclusive")) for r in rows)
    # 2D against 1D: collapses 3/3 and 1/3 (see THESIS_COLLAPSED).
    assert "| 3/3, 1/3 |" in next(r for r in rows if r.startswith("| 2D KA-DDPG beats 1D"))
    assert "## Table 5.3" in (tmp_path / "tables.md").read_text()


def test_cli_names_a_folder_without_results(tmp_path, monkeypatch):
    from kamma_jax.errors import UserError

    monkeypatch.setattr(sys, "argv", ["stats", str(tmp_path / "none")])
    with pytest.raises(UserError, match="holds no results.json"):
        stats.main()


def test_orderings_of_a_grid_no_claim_applies_to_say_so():
    results = json.loads(THESIS.read_text())
    results["variants"] = {"kamma": results["variants"]["kamma"]}
    md = stats.orderings_md(results, reps=100)
    assert "No ordering applies" in md and "holds only kamma." in md
    assert "| claim |" not in md
    assert "2D KA-DDPG beats 1D (ka-ddpg-2d against ka-ddpg-1d)" in md


def test_adaptive_options_are_judged_against_their_clock_row():
    # Clock: tracking errors 0.35, 0.36, hand-over at episode 2816 in both seeds. kamma-early:
    # 0.34, 0.37 (of the four seed pairs it wins 0.34 < 0.35, 0.36, loses 0.37 twice: P = 0.5),
    # hands over at 2048 and 2304 (every pair sooner: P = 1, an interval of [1, 1], reproduced).
    # kamma-sched: one seed never hands over (later than any), the other at 1792: P = 2/4 = 0.5.
    # kamma-q keeps the clock's p, so only its tracking is judged. The claims read the hand-over
    # for good; the first arrival (here 100 episodes earlier) is not judged.
    def row(te, handover):
        first = [None if e is None else e - 100 for e in handover]
        return {"tracking_error": [[v] for v in te], "handover_final_episode": handover,
                "handover_episode": first}

    results = {"grid": "adaptive", "seeds": [20, 21], "commands": [1.5],
               "controller": {"tracking_error": [0.367]},
               "variants": {"kamma": row([0.35, 0.36], [2816, 2816]),
                            "kamma-early": row([0.34, 0.37], [2048, 2304]),
                            "kamma-sched": row([0.35, 0.36], [None, 1792]),
                            "kamma-q": row([0.30, 0.31], [2816, 2816])}}
    md = stats.orderings_md(results, reps=200)
    early = cells(md, "kamma-early hands over for good sooner than the fixed clock")
    assert early[5:8] == ["2048, 2304", "2816, 2816", "1.00 [1.00, 1.00]"]
    assert early[-1] == "**reproduced**"
    assert cells(md, "kamma-early tracks better than the fixed clock")[7].startswith("0.50 ")
    assert cells(md, "kamma-sched hands over for good sooner than the fixed clock")[5:7] == ["never, 1792",
                                                                                   "2816, 2816"]
    assert cells(md, "kamma-sched hands over for good sooner than the fixed clock")[7].startswith("0.50 ")
    assert cells(md, "kamma-q tracks better than the fixed clock")[7] == "1.00 [1.00, 1.00]"
    assert "kamma-q hands over" not in md and "kamma-gv" not in md


def test_a_triggered_curriculum_is_judged_on_when_it_reaches_full_width():
    # The GV clock widens at episode 2816 in both seeds; kamma-gv-cur at 2688 in one seed (sooner
    # in both pairs) and never in the other (later in both): P = 2/4 = 0.5. kamma-gv-q keeps the
    # clock's curriculum, so only its tracking is judged.
    def row(te, full):
        return {"tracking_error": [[v] for v in te], "curriculum_full_episode": full}

    results = {"grid": "adaptive", "seeds": [20, 21], "commands": [1.5],
               "controller": {"tracking_error": [0.367]},
               "variants": {"kamma-gv": row([0.35, 0.36], [2816, 2816]),
                            "kamma-gv-cur": row([0.35, 0.36], [2688, None]),
                            "kamma-gv-q": row([0.35, 0.36], [2816, 2816])}}
    md = stats.orderings_md(results, reps=200)
    cur = cells(md, "kamma-gv-cur widens its curriculum sooner than the fixed clock")
    assert cur[3] == "curriculum_full_episode (lower is better)"
    assert cur[5:7] == ["2688, never", "2816, 2816"] and cur[7].startswith("0.50 ")
    assert "kamma-gv-q widens" not in md
