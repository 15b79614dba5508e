"""The time-to-quality and pack-scaling benchmarks: their metrics on hand-computed curves
(pure numpy) and one tiny end-to-end run of each command line (CPU, learns nothing)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from benchmarks.common import CompileSpans, device_info
from benchmarks.time_to_quality import (
    Run,
    mean_over_window,
    median_time,
    merge,
    plotted,
    ramp_errors,
    run_metrics,
    scoring_env,
    summarize,
    time_to_stay,
    time_to_threshold,
)
from tests.conftest import PATIENCE_S

ROOT = Path(__file__).resolve().parent.parent


def test_time_to_threshold_interpolates_the_first_crossing():
    t, e = [0.0, 10.0, 20.0, 30.0], [1.0, 0.6, 0.2, 0.5]
    # 0.6 -> 0.2 between 10 and 20 s crosses 0.4 half way: 15 s; the later rise does not matter
    assert time_to_threshold(t, e, 0.4) == pytest.approx(15.0)
    assert time_to_threshold(t, e, 0.6) == pytest.approx(10.0)   # exactly at an evaluation
    assert time_to_threshold(t, e, 1.0) == 0.0                   # already there at the start
    assert time_to_threshold(t, e, 0.1) is None                  # never reached


def test_time_to_stay_is_the_crossing_after_the_last_evaluation_above():
    t, e = [0.0, 10.0, 20.0, 30.0], [1.0, 0.2, 0.5, 0.3]
    # first at 0.4 at 7.5 s (1.0 -> 0.2), back above at 20 s, down for good from 25 s (0.5 -> 0.3)
    assert time_to_threshold(t, e, 0.4) == pytest.approx(7.5)
    assert time_to_stay(t, e, 0.4) == pytest.approx(25.0)
    assert time_to_stay(t, e, 0.5) == pytest.approx(6.25)          # 0.5 at 20 s is not above
    assert time_to_stay(t, e, 1.0) == 0.0                          # never above
    assert time_to_stay(t, [1.0, 0.2, 0.3, 0.5], 0.4) is None      # above at the end
    assert time_to_stay(t, e, 0.25) is None                        # 0.3 at the end


def test_mean_over_window_is_the_trapezoid_time_average():
    t, e = [0.0, 10.0, 20.0], [1.0, 0.5, 0.5]
    assert mean_over_window(t, e, 20.0) == pytest.approx((7.5 + 5.0) / 20)
    # window inside a segment: interpolated end point, 0..10 s then 10..15 s at 0.5
    assert mean_over_window(t, e, 15.0) == pytest.approx((7.5 + 2.5) / 15)
    assert mean_over_window(t, e, 5.0) == pytest.approx(0.875)   # (1 + 0.75) / 2


def test_run_metrics_and_medians_count_never_reached_as_infinitely_late():
    m = run_metrics([0.0, 10.0], [1.0, 0.2], [0, 800], 0.6, 10.0)
    # 0.6 halfway down the one segment: at 5 s, with half its 800 env steps
    assert m == {"time_to_controller_s": pytest.approx(5.0), "env_steps_to_controller": 400.0,
                 "time_to_stay_s": pytest.approx(5.0), "best_tracking_error": 0.2,
                 "auc": pytest.approx(0.6)}
    # crossing inside the second segment (0.8 -> 0.4 over 10-20 s: 0.6 at 15 s), where the env
    # steps go 1,000 -> 3,000; never reached: no env steps either
    m = run_metrics([0.0, 10.0, 20.0], [1.0, 0.8, 0.4], [0, 1000, 3000], 0.6, 20.0)
    assert (m["time_to_controller_s"], m["env_steps_to_controller"]) == (pytest.approx(15.0), 2000.0)
    assert run_metrics([0.0, 10.0], [1.0, 0.8], [0, 10], 0.6, 10.0)["env_steps_to_controller"] is None
    assert median_time([5.0, None, 7.0]) == 7.0
    assert median_time([5.0, None, None]) is None


def test_summarize_uses_the_common_window_of_all_runs():
    def run(seed, times, errors):
        return {"seed": seed, "compile_s": 1.0, "times_s": times, "env_steps": [0] * len(times),
                "tracking_error": errors}

    payload = {"controller_tracking_error": 0.5, "trainers": {
        "a": {"runs": [run(0, [0.0, 10.0, 20.0], [1.0, 0.0, 0.0]),
                       run(1, [0.0, 20.0], [1.0, 1.0])]},
        "b": {"runs": [run(0, [0.0, 10.0], [1.0, 0.6])]}}}
    out = summarize(payload)
    assert out["common_window_s"] == 10.0
    a = out["trainers"]["a"]
    assert [r["time_to_controller_s"] for r in a["runs"]] == [pytest.approx(5.0), None]
    assert a["summary"]["reached"] == 1 and a["summary"]["time_to_controller_s"] is None
    assert a["runs"][0]["auc"] == pytest.approx(0.5)
    assert out["trainers"]["b"]["summary"]["auc"] == pytest.approx(0.8)


def test_snapshots_at_zero_every_period_and_at_the_budget():
    run = Run(seed=0, every_s=2.0, budget_s=5.0)
    clocks = [0.0, 0.7, 2.1, 2.5, 4.4, 5.3]
    read: list[float] = []

    def params(c: float) -> np.float32:
        read.append(c)
        return np.float32(c)

    stops = [run.offer(c, int(10 * c), lambda c=c: params(c)) for c in clocks]
    assert stops == [False] * 5 + [True]
    assert run.times_s == [0.0, 2.1, 4.4, 5.3]
    assert read == run.times_s  # the parameters are read only when a snapshot is due
    assert run.params == [np.float32(c) for c in run.times_s]


def test_compile_spans_merge_nested_and_clip_to_the_window():
    spans = CompileSpans()
    spans.close()
    spans.spans = [(0.0, 4.0), (1.0, 2.0), (3.0, 6.0), (8.0, 9.0)]
    assert spans.seconds(0.0, 10.0) == pytest.approx(7.0)
    assert spans.seconds(5.0, 8.5) == pytest.approx(1.5)


def _run(module: str, *args: str) -> str:
    res = subprocess.run([sys.executable, "-m", module, *args], cwd=ROOT, capture_output=True,
                         text=True, timeout=PATIENCE_S)
    assert res.returncode == 0, res.stderr[-3000:]
    return res.stdout


def test_time_to_quality_runs_end_to_end(tmp_path):
    out, png = tmp_path / "ttq.json", tmp_path / "ttq.png"
    # no --envs: the smoke run shrinks every trainer's env count itself (PPO's own is 8,192)
    stdout = _run("benchmarks.time_to_quality", "--smoke", "--seeds", "20",
                  "--budget-s", "2", "--eval-every-s", "1", "--json", str(out), "--png", str(png))
    assert "time to Controller s" in stdout
    res = json.loads(out.read_text())
    assert png.stat().st_size > 0
    # ours ships an average of its actor (policy_average_steps 200): its online actor is scored too
    assert set(res["trainers"]) == {"ours", "ours-last", "sac", "ppo"}
    settings = {n: t["settings"] for n, t in res["trainers"].items()}
    assert settings["ours"]["train"]["num_envs"] == 4
    assert settings["ours"]["agent"]["policy_average_steps"] == 200
    shipped, last = res["trainers"]["ours"]["runs"][0], res["trainers"]["ours-last"]["runs"][0]
    assert shipped["times_s"] == last["times_s"]
    # the average starts as the actor, then trails it: one curve at 0 s, two afterwards
    assert shipped["tracking_error"][0] == last["tracking_error"][0]
    assert shipped["tracking_error"][-1] != last["tracking_error"][-1]
    assert settings["sac"]["num_envs"] == settings["ppo"]["num_envs"] == 4
    assert res["ramp"] == [1.0, 2.0, 5] and 0 < res["controller_tracking_error"] < 2
    for name, t in res["trainers"].items():
        assert {"settings", "runs", "summary"} <= set(t), name
        (r,) = t["runs"]
        assert r["times_s"][0] == 0.0 and r["times_s"][-1] >= 2.0
        assert np.all(np.diff(r["times_s"]) > 0) and np.all(np.diff(r["env_steps"]) > 0)
        assert len(r["tracking_error"]) == len(r["times_s"])
        assert all(0 < e < 2 for e in r["tracking_error"])
        assert r["compile_s"] > 0 and {"time_to_controller_s", "best_tracking_error",
                                       "auc"} <= set(r)
    # merging two outputs gives one trainer with both runs
    merged = summarize(merge([str(out), str(out)]))
    assert len(merged["trainers"]["ours"]["runs"]) == 2
    assert math.isclose(merged["common_window_s"], res["common_window_s"])


def test_ramp_scoring_in_cpu_blocks_keeps_each_snapshot_in_its_place(env, monkeypatch):
    """Snapshots are scored in blocks on the CPU (evaluate.map_agents: one vmap of 32 snapshots
    x 50 commands hung jaxlib 0.10.2). Constant brax actions -1 (zero torque: the robot stays at
    rest, error = the mean command, 1.5 m/s) and +1 (full torque), as [-1, +1, -1] in blocks of
    one: the first and last score 1.5, the middle one less."""
    import jax.numpy as jnp

    from kamma_jax import evaluate

    monkeypatch.setattr(evaluate, "CPU_EPISODES_PER_BLOCK", 3)
    score = ramp_errors(env, lambda a, obs: jnp.full(4, a), (1.0, 2.0, 3))
    rest, full, rest2 = score(jnp.array([-1.0, 1.0, -1.0]))
    assert rest == pytest.approx(1.5, abs=2e-3) and rest2 == rest
    assert full < 1.0


def test_scoring_robot_can_differ_from_the_trainers_only_where_the_policy_fits():
    """--score-set: train at 300 Hz physics, score at the default 600 Hz (10 Hz control: 30 and 60
    substeps); a scoring episode of another length or control rate is refused, naming it."""
    from kamma_jax import config as C
    from kamma_jax.packs import make_env

    cfg = C.override(C.ExperimentConfig(), ["robot.physics_hz=300"])
    env = make_env(cfg)
    assert scoring_env(cfg, env, []) is env
    score = scoring_env(cfg, env, ["robot.physics_hz=600"])
    assert (env.robot.substeps, score.robot.substeps) == (30, 60)
    with pytest.raises(SystemExit, match="scoring episode has 50 control steps, the trainer's 100"):
        scoring_env(cfg, env, ["robot.episode_steps=50"])
    with pytest.raises(SystemExit, match="scoring control rate is 20 Hz, the trainer's 10"):
        scoring_env(cfg, env, ["robot.control_hz=20"])


def _ttq_part(path: Path, trainers: dict[str, dict]) -> str:
    run = {"seed": 20, "times_s": [0.0, 10.0], "tracking_error": [0.6, 0.3], "env_steps": [0, 9]}
    path.write_text(json.dumps({"controller_tracking_error": 0.4, "trainers": {
        name: {"settings": settings, "runs": [run]} for name, settings in trainers.items()}}))
    return str(path)


def test_merge_keeps_labelled_configs_apart_and_refuses_mixing_them(tmp_path):
    a = _ttq_part(tmp_path / "a.json", {"ours": {"num_envs": 256}, "ppo": {"num_envs": 8192}})
    b = _ttq_part(tmp_path / "b.json", {"ours-1024": {"num_envs": 1024}})
    c = _ttq_part(tmp_path / "c.json", {"ours": {"num_envs": 1024}})
    merged = merge([a, b, a])
    assert {n: len(t["runs"]) for n, t in merged["trainers"].items()} == {
        "ours": 2, "ppo": 2, "ours-1024": 1}
    assert "source" not in merged["trainers"]["ours"]
    with pytest.raises(SystemExit, match="'ours' has other settings than in .*a.json"):
        merge([a, c])


def test_figure_draws_the_trainers_named_in_their_order_and_refuses_unknown_ones(tmp_path):
    merged = merge([_ttq_part(tmp_path / "a.json", {"ours": {}, "ppo": {}, "ours-last": {}})])
    assert plotted(merged, None) == ["ours", "ppo", "ours-last"]
    assert plotted(merged, ["ppo", "ours"]) == ["ppo", "ours"]
    with pytest.raises(SystemExit, match="--plot sac: no such trainer here; there are ours, ppo, "
                                         "ours-last"):
        plotted(merged, ["ours", "sac"])


def test_time_to_quality_packs_our_seeds_on_one_clock(tmp_path):
    out = tmp_path / "ttq.json"
    _run("benchmarks.time_to_quality", "--smoke", "--trainers", "ours", "--pack-ours", "--envs",
         "4", "--seeds", "20", "21", "--budget-s", "2", "--eval-every-s", "1", "--json", str(out),
         "--ours-label", "ours-4")
    a, b = json.loads(out.read_text())["trainers"]["ours-4"]["runs"]
    assert (a["seed"], b["seed"]) == (20, 21)
    assert a["times_s"] == b["times_s"] and a["env_steps"] == b["env_steps"]  # one program
    assert a["tracking_error"][0] != b["tracking_error"][0]  # two agents' own initial actors


def test_pack_scaling_runs_end_to_end(tmp_path):
    out = tmp_path / "packs.json"
    stdout = _run("benchmarks.pack_scaling", "--smoke", "--agents", "1", "2", "--envs", "4",
                  "--iterations", "10", "--repeats", "1", "--raw-envs", "4", "--json", str(out))
    assert "ms_per_iteration" in stdout and "latency-bound" in stdout
    res = json.loads(out.read_text())
    assert [r["agents"] for r in res["rows"]] == [1, 2]
    for r in res["rows"]:
        assert r["ms_per_iteration"] > 0 and r["compile_s"] > 0
        assert r["env_steps_per_s_total"] == pytest.approx(
            r["agents"] * r["env_steps_per_s_per_agent"])
        assert r["peak_memory_gib"] == "n/a" or r["peak_memory_gib"] > 0
    assert res["rows"][0]["total_over_1_agent"] == pytest.approx(1.0)
    assert [r["envs"] for r in res["raw"]] == [4]
    assert isinstance(res["latency_bound"], bool)


def test_cpu_env_blocks_runs_end_to_end(tmp_path):
    """Both modes of a small batch finish in their own processes; a block that does not divide
    the env count is refused before anything runs."""
    out = tmp_path / "blocks.json"
    stdout = _run("benchmarks.cpu_env_blocks", "--envs", "8", "--block", "4", "--tries", "1",
                  "--timeout", "300", "--json", str(out))
    assert "s_per_step" in stdout
    rows = json.loads(out.read_text())["rows"]
    assert [(r["mode"], r["finished"]) for r in rows] == [("one vmap", "1 of 1"),
                                                         ("blocks of 4", "1 of 1")]
    bad = subprocess.run([sys.executable, "-m", "benchmarks.cpu_env_blocks", "--envs", "6",
                          "--block", "4"], cwd=ROOT, capture_output=True, text=True)
    assert bad.returncode == 2 and "--block 4 must divide every --envs value [6]" in bad.stderr


def test_the_commit_stamp_can_be_named(monkeypatch):
    # The GPU machine's tree carries a stale .git: KAMMA_COMMIT names the measured commit.
    monkeypatch.setenv("KAMMA_COMMIT", "c0ffee1")
    assert device_info()["commit"] == "c0ffee1"


@pytest.mark.parametrize("layernorm", [False, True])
def test_the_critic_ensemble_is_the_per_head_critic_with_stacked_parameters(layernorm):
    import jax
    import jax.numpy as jnp

    from benchmarks.update_cost import HeadsCritic
    from kamma_jax.networks import Critic

    obs, act = jnp.linspace(-1, 1, 3 * 5).reshape(3, 5), jnp.full((3, 2), 0.3)
    heads = HeadsCritic((8, 4), heads=2)
    params = heads.init(jax.random.key(1), obs, act)["params"]
    ensemble = Critic((8, 4), heads=2)
    shapes = ensemble.init(jax.random.key(2), obs, act)["params"]
    stacked = jax.tree.map(lambda a, b: jnp.stack([a, b]), params["MLP_0"], params["MLP_1"])
    assert jax.tree.map(jnp.shape, stacked) == jax.tree.map(jnp.shape, shapes["heads"])
    q_heads = heads.apply({"params": params}, obs, act, layernorm)
    q_ens = ensemble.apply({"params": {"heads": stacked}}, obs, act, layernorm)
    assert q_ens.shape == (3, 2)
    np.testing.assert_allclose(q_ens, q_heads, rtol=1e-5, atol=1e-6)
    assert float(jnp.abs(q_heads[:, 0] - q_heads[:, 1]).max()) > 1e-3  # the heads differ
