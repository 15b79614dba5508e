"""Merging a grid run in parts: the 3-seed thesis results (tests/data) split into two part
folders, one with a variant under another name, merged back as the thesis grid; and each check
that refuses a part that is not the grid's (another config, code before a field, another
evaluation, a seed twice, a variant missing); more seeds of a variant from another part."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

from kamma_jax import config as C
from kamma_jax import merge, plots
from kamma_jax.errors import UserError
from kamma_jax.grid import load_grid, tables_md

ROOT = Path(__file__).resolve().parent.parent
THESIS = ROOT / "tests" / "data" / "thesis_3seeds_results.json"
FIRST = ("ka-ddpg-1d", "ka-ddpg-2d", "ka-ddpg-4d")


@pytest.fixture(scope="module")
def grid():
    return load_grid("thesis")


@pytest.fixture
def parts(tmp_path, grid):
    """Part a: the three KA-DDPG variants; part b: the six KAMMA ones, KAMMA 4D named 'kamma-x'.
    Each variant carries the thesis grid's config as today's code writes it."""
    full = json.loads(THESIS.read_text())
    for n, row in full["variants"].items():
        row["config"] = C.to_dict(grid.variants[n])
    made = {}
    for part, names in (("a", FIRST), ("b", [n for n in full["variants"] if n not in FIRST])):
        res = copy.deepcopy(full)
        res["variants"] = {("kamma-x" if n == "kamma" else n): full["variants"][n] for n in names}
        (tmp_path / part).mkdir()
        (tmp_path / part / "results.json").write_text(json.dumps(res))
        made[part] = tmp_path / part
    return made


def rewrite(path: Path, change) -> None:
    res = json.loads((path / "results.json").read_text())
    change(res)
    (path / "results.json").write_text(json.dumps(res))


def run(parts, tmp_path, **kw):
    return merge.merge("thesis", [parts["a"], parts["b"]], tmp_path / "merged",
                       {"kamma-x": "kamma"}, **kw)


def test_parts_merge_back_into_the_grid(parts, tmp_path, grid):
    m = run(parts, tmp_path)
    assert list(m["variants"]) == list(grid.variants) and m["missing"] == []
    # Run directories stay in the parts, named from the merged folder beside them.
    run_dir = json.loads(THESIS.read_text())["variants"]["kamma"]["run_dir"]
    assert m["variants"]["kamma"]["run_dir"] == f"../b/{run_dir}"
    assert m["variants"]["ka-ddpg-1d"]["run_dir"] == f"../a/{run_dir}"
    assert [p["variants"] for p in m["parts"]] == [list(FIRST), [
        "kamma-x", "kamma-il", "kamma-gv", "kamma-bd", "kamma-gv-fifo", "kamma-bd-fifo"]]
    # KAMMA 4D's seeds 0.357, 0.714 and 0.803 m/s (tests/test_stats.py): mean 0.625, median
    # 0.714, the 3-seed interval from the smallest seed to the largest.
    kamma = next(x for x in tables_md(m, m["tables"], reps=300).splitlines()
                 if x.startswith("| kamma |"))
    assert "| 0.625 [0.357, 0.803] | 0.714 |" in kamma


def test_another_config_is_refused_by_field(parts, tmp_path):
    rewrite(parts["b"], lambda r: r["variants"]["kamma-il"]["config"]["agent"].update(gamma=0.9))
    with pytest.raises(UserError, match=r"'kamma-il' is not the grid's 'kamma-il': differs in "
                                         r"agent\.gamma$"):
        run(parts, tmp_path)


def test_a_field_older_code_lacked_must_be_named(parts, tmp_path):
    rewrite(parts["a"], lambda r: r["variants"]["ka-ddpg-2d"]["config"]["task"].pop("obs_torques"))
    with pytest.raises(UserError, match=r"lacks task\.obs_torques \(older code"):
        run(parts, tmp_path)
    assert run(parts, tmp_path, allow_absent=("task.obs_torques",))["allowed_absent"] == [
        "task.obs_torques"]
    # An absent field counts at its default: one the grid sets otherwise is a difference.
    rewrite(parts["a"], lambda r: r["variants"]["ka-ddpg-2d"]["config"]["agent"].pop("gamma"))
    with pytest.raises(UserError, match=r"differs in agent\.gamma$"):
        run(parts, tmp_path, allow_absent=("task.obs_torques", "agent.gamma"))


def scale_controller(res: dict, factor: float) -> None:
    res["controller"]["tracking_error"] = [factor * x for x in res["controller"]["tracking_error"]]


def test_another_evaluation_is_refused(parts, tmp_path):
    # Another program's rounding of the batched physics (1e-5 relative) is the same evaluation;
    # a Controller 1 % off, or another ramp, is not.
    rewrite(parts["b"], lambda r: scale_controller(r, 1 + 1e-5))
    assert run(parts, tmp_path)["missing"] == []
    rewrite(parts["b"], lambda r: scale_controller(r, 1.01))
    with pytest.raises(UserError, match=r"evaluated differently .*\(other controller "
                                        r"tracking_error\)"):
        run(parts, tmp_path)
    rewrite(parts["a"], lambda r: r["commands"].__setitem__(0, r["commands"][0] + 1e-6))
    with pytest.raises(UserError, match=r"\(other commands, controller tracking_error\)"):
        run(parts, tmp_path)


def test_missing_twice_and_unknown_names(parts, tmp_path):
    # Without the rename, part b's 'kamma-x' is no variant of the grid: left out, KAMMA missing.
    with pytest.raises(UserError, match="the parts lack kamma of grid 'thesis'"):
        merge.merge("thesis", [parts["b"], parts["a"]], tmp_path / "m", {})
    partial = merge.merge("thesis", [parts["b"]], tmp_path / "m", {}, partial=True)
    assert partial["parts"][0]["ignored"] == ["kamma-x"] and partial["missing"] == [
        *FIRST, "kamma"]
    assert partial["tables"] == {"5.2": ["kamma-il", "controller"],
                                 "5.3": ["kamma-gv", "kamma-bd", "kamma-gv-fifo", "kamma-bd-fifo"]}
    with pytest.raises(UserError, match=r"'ka-ddpg-1d' has seeds \[20, 21, 22\] in two parts"):
        merge.merge("thesis", [parts["a"], parts["a"]], tmp_path / "m", {})
    with pytest.raises(UserError, match="no part has a variant 'kamma-y'"):
        merge.merge("thesis", [parts["a"], parts["b"]], tmp_path / "m",
                    {"kamma-x": "kamma", "kamma-y": "kamma"})
    with pytest.raises(UserError, match="expected OLD=NEW"):
        merge.parse_renames(["kamma"])
    with pytest.raises(UserError, match="holds no results.json"):
        merge.merge("thesis", [tmp_path], tmp_path / "m", {})


def test_a_part_given_as_its_results_file(parts, tmp_path):
    # A grid's results kept under another name beside its runs/ (as results/gpu-dr-default's
    # integral_results.json): its run directories are still named from its folder.
    (parts["b"] / "results.json").rename(parts["b"] / "integral_results.json")
    m = merge.merge("thesis", [parts["a"], parts["b"] / "integral_results.json"],
                    tmp_path / "merged", {"kamma-x": "kamma"})
    assert m["variants"]["kamma"]["run_dir"].startswith("../b/runs/pack0-")


def test_wall_time_counts_a_reused_pack_by_its_stored_training(parts, tmp_path):
    # Part a re-run into its finished folder (0.1 s of reading; compile 20 s, train 200 s kept
    # from its first run) beside part b trained whole in 300 s: 20 + 200 + 300.
    rewrite(parts["a"], lambda r: r["packs"][0].update(reused=True, wall_s=0.1, compile_s=20.0,
                                                        train_s=200.0))
    rewrite(parts["b"], lambda r: r["packs"][0].update(wall_s=300.0))
    assert run(parts, tmp_path)["wall_s"] == pytest.approx(520.0)


def test_cli_writes_the_merged_grid(parts, tmp_path, monkeypatch, capsys):
    drawn = []  # the figures read the parts' metrics.csv, which tests/data does not keep
    monkeypatch.setattr(merge.plots, "grid_figures", lambda res, tables, out: drawn.append(out))
    out = tmp_path / "merged"
    merge.main(["thesis", str(parts["a"]), str(parts["b"]), "--out", str(out),
                "--rename", "kamma-x=kamma", "--reps", "100"])
    res = json.loads((out / "results.json").read_text())
    assert res["grid"] == "thesis" and res["variants"]["kamma"]["parts"] == [str(parts["b"])]
    assert "## Table 5.3" in (out / "tables.md").read_text() and drawn == [out]
    orderings = (out / "orderings.md").read_text()
    # 2D against 1D: 3/3 and 1/3 collapsed, as in the unsplit results (tests/test_stats.py).
    assert "| 3/3, 1/3 |" in next(r for r in orderings.splitlines()
                                  if r.startswith("| 2D KA-DDPG beats 1D"))
    assert "still missing" not in capsys.readouterr().out


def test_more_seeds_from_another_part_are_joined(parts, tmp_path):
    later = tmp_path / "c"  # part a run again on seeds 23-25 (--first-seed 23)
    later.mkdir()
    res = json.loads((parts["a"] / "results.json").read_text())
    res["seeds"] = [23, 24, 25]  # 2026-12-13's grid kept one seed list for all variants
    (later / "results.json").write_text(json.dumps(res))
    m = merge.merge("thesis", [parts["a"], parts["b"], later], tmp_path / "merged",
                    {"kamma-x": "kamma"})
    one = m["variants"]["ka-ddpg-1d"]
    assert one["seeds"] == [20, 21, 22, 23, 24, 25] and m["seeds"] == list(range(20, 26))
    assert len(one["tracking_error"]) == 6 and one["parts"] == [str(parts["a"]), str(later)]
    # ka-ddpg-2d collapsed on all three seeds (tests/test_stats.py): all six now.
    row = next(x for x in tables_md(m, m["tables"], reps=100).splitlines()
               if x.startswith("| ka-ddpg-2d |"))
    assert "| 6/6 |" in row
    # Each seed's training curve is read from its own part's metrics.csv.
    agents = one["agents"]
    for part, q in ((parts["a"], 1.0), (later, 2.0)):
        csv = part / one["run_dir"].split("/", 2)[2] / "metrics.csv"
        csv.parent.mkdir(parents=True)
        csv.write_text("chunk,agent,label,episodes,q_mean\n" + "".join(
            f"{c},{j},x,{10 * c},{q * (j + 1)}\n" for j in agents[:3] for c in (1, 2)))
    (tmp_path / "merged").mkdir()  # the command line makes --out before it merges
    seeds = plots._seed_histories(m, tmp_path / "merged", "ka-ddpg-1d")
    assert [h["q_mean"][0] for h in seeds] == [1.0 * (j + 1) for j in agents[:3]] + [
        2.0 * (j + 1) for j in agents[:3]]
    # Parts written by grid code that kept other per-seed lists do not join.
    res["variants"]["ka-ddpg-1d"].pop("convergence_episode")
    (later / "results.json").write_text(json.dumps(res))
    with pytest.raises(UserError, match=r"differ in which per-seed results they hold "
                                        r"\(convergence_episode\)"):
        merge.merge("thesis", [parts["a"], parts["b"], later], tmp_path / "merged",
                    {"kamma-x": "kamma"})
