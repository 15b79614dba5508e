"""Shift tables joined over runs: seeds joined per variant, shifts named by their settings, and
the ratios, counts and probabilities of hand-made evaluation files computed by hand."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from kamma_jax import config as C
from kamma_jax import shift_tables
from kamma_jax.errors import UserError
from tests.conftest import TINY

CFG = C.from_dict(TINY)


def write_run(root: Path, shifts: dict[str, tuple[dict, float, dict[str, list[float]]]]) -> Path:
    """A run directory with config.yaml and one eval_shift file per entry:
    file name -> (settings, Controller error per command, {label: per-command errors})."""
    root.mkdir(parents=True)
    C.save(CFG, root / "config.yaml")
    for name, (settings, ctrl, agents) in shifts.items():
        (root / f"eval_shift_{name}.json").write_text(json.dumps({
            "shift": name, "settings": settings, "labels": list(agents),
            "policy": {"tracking_error": list(agents.values())},
            "controller": {"tracking_error": [ctrl, ctrl]}}))
    return root


@pytest.fixture
def two_runs(tmp_path) -> list[str]:
    """Variant a: seeds 0-1 in run one, seed 2 in run two; variant b: seed 0 in run two. Run one
    wrote its mass shift with --set (robot.mass=30.0), run two with the suite's name."""
    heavy = {"robot.mass": 1.2 * CFG.robot.mass}
    one = write_run(tmp_path / "one", {
        "nominal": ({}, 0.4, {"a/seed0": [0.3, 0.5], "a/seed1": [0.2, 0.4]}),
        "robot.mass=30.0": (heavy, 0.5, {"a/seed0": [0.6, 0.6], "a/seed1": [0.4, 0.4]})})
    two = write_run(tmp_path / "two", {
        "nominal": ({}, 0.4, {"a/seed2": [0.5, 0.5], "b/seed0": [0.6, 0.8]}),
        "mass+20pct": (heavy, 0.5, {"a/seed2": [0.5, 0.5], "b/seed0": [0.45, 0.45]})})
    return [str(one), str(two)]


def test_seeds_join_across_runs_and_shifts_by_settings(two_runs):
    cells, order = shift_tables.join(two_runs, {})
    assert order == ["nominal", "mass+20pct"]
    a = cells["nominal"]["a"]
    # seed means 0.4, 0.3, 0.5: mean 0.4 against the Controller's 0.4, two at or below it
    assert a.seeds == ["a/seed0", "a/seed1", "a/seed2"]
    assert a.ratio() == pytest.approx(1.0) and a.at_or_below() == 2
    heavy = cells["mass+20pct"]
    # 0.6, 0.4, 0.5 against 0.5: ratio 1.0, two at or below; b alone 0.45 / 0.5
    assert heavy["a"].ratio() == pytest.approx(1.0) and heavy["a"].at_or_below() == 2
    assert heavy["b"].ratio() == pytest.approx(0.9) and heavy["b"].at_or_below() == 1


def test_table_and_probability_of_improvement(two_runs):
    cells, order = shift_tables.join(two_runs, {"b": "bee"})
    md = shift_tables.table(cells, order, [("bee", "a")], reps=2000)
    rows = {line.split(" | ")[0].strip("| "): line for line in md.splitlines()[2:]}
    assert "1.000× (2/3; 0.5000)" in rows["nominal"]
    assert "1.750× (0/1; 0.7000)" in rows["nominal"]
    # b's one seed (0.45) beats two of a's three (0.6, 0.5) and loses to 0.4: P = 2/3; nominal
    # b (0.7) beats none of them
    assert rows["mass+20pct"].endswith("| 0.67 [0.00, 1.00] |")
    assert "| 0.00 [0.00, 0.00] |" in rows["nominal"]


def test_a_seed_given_twice_or_another_controller_is_refused(two_runs, tmp_path):
    with pytest.raises(UserError, match="a/seed0 under nominal is in two of the runs"):
        shift_tables.join([two_runs[0], two_runs[0]], {})
    other = write_run(tmp_path / "other", {"nominal": ({}, 0.45, {"c/seed0": [0.3, 0.3]})})
    with pytest.raises(UserError, match="Controller's error under nominal is 0.4500"):
        shift_tables.join([two_runs[0], str(other)], {})


def test_one_variant_trained_twice_is_told_apart_by_a_rename_in_one_run(two_runs, tmp_path):
    # The same two seeds of a again (another training of them): joined as is they collide; with
    # run two renamed they are a second variant, equal seed for seed: P(better) = 1/2 (ties half).
    again = write_run(tmp_path / "again", {
        "nominal": ({}, 0.4, {"a/seed0": [0.3, 0.5], "a/seed1": [0.2, 0.4]})})
    with pytest.raises(UserError, match="a/seed0 under nominal is in two of the runs"):
        shift_tables.join([two_runs[0], str(again)], {})
    cells, order = shift_tables.join([two_runs[0], str(again)], {"a": "x"},
                                     {str(again): {"a": "a-long"}})
    assert sorted(cells["nominal"]) == ["a-long", "x"] and cells["mass+20pct"].keys() == {"x"}
    md = shift_tables.table(cells, order, [("a-long", "x")], reps=200)
    nominal = md.splitlines()[2]
    assert nominal.count("0.875× (2/2; 0.4000)") == 2 and nominal.split(" | ")[-1].startswith("0.50 [")
    with pytest.raises(UserError, match="--rename-in elsewhere: not one of the runs given"):
        shift_tables.join([two_runs[0]], {}, {"elsewhere": {"a": "b"}})
    with pytest.raises(UserError, match="given twice; put all its OLD=NEW in one"):
        shift_tables.main([str(again), "--rename-in", str(again), "a=b",
                           "--rename-in", str(again), "a=c"])
