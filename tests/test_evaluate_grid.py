"""Evaluation metrics on hand-made trajectories, the reference rows, the grid and the notebook."""

from __future__ import annotations

import json
import os
import shutil
import warnings
from pathlib import Path

import numpy as np

from kamma_jax import config as C
from kamma_jax.envs import Episode
from kamma_jax.evaluate import _nan_summary, convergence, episode_metrics, evaluate_run, reference_rows
from kamma_jax.packs import make_env, nominal_env
from tests.conftest import PATIENCE_S

ROOT = Path(__file__).resolve().parent.parent


def test_metrics_on_a_hand_made_trajectory():
    dt = 0.1
    # 40 steps: speed 0.04, 0.08, ... 1.0 over 25 steps, then holds 1.0; command 1.0.
    speeds = np.concatenate([0.04 * np.arange(1, 26), np.ones(15)])[None]
    torques = np.zeros((1, 40, 4))
    torques[0, 25:, :] = 1.0  # one jump of 1 N m on four wheels: sum of squares 4, once
    rewards = -np.linspace(1.0, 40.0, 40)[None]  # -1, -2, ..., -40: sum -820
    m = episode_metrics(Episode(speeds, torques, np.zeros((1, 40)), rewards), np.array([1.0]), dt)
    np.testing.assert_allclose(m["env_return"], [-820.0])
    # errors 1 - 0.04 k, k = 1..25: sum 25 - 0.04 * 325 = 12, over 40 steps.
    np.testing.assert_allclose(m["tracking_error"], [12 / 40])
    np.testing.assert_allclose(m["smoothness"], [4.0 / 39])
    # last 3 s = last 30 steps: k = 11..25 give 15 - 0.04 * 270 = 4.2, the rest 0.
    np.testing.assert_allclose(m["steady_state_error"], [4.2 / 30])
    # within 5 % (speed >= 0.95) first at k = 24: t = 2.4 s.
    np.testing.assert_allclose(m["rise_time"], [2.4])
    never = episode_metrics(Episode(np.full((1, 40), 0.5), torques, np.zeros((1, 40)), rewards),
                            np.array([1.0]), dt)
    assert np.isnan(never["rise_time"][0])
    np.testing.assert_allclose(never["steady_state_error"], [0.5])


def test_summary_skips_unreached_rise_times_quietly():
    # Rise times 2, NaN (never within 5 %), 4: mean 3, std 1; none reached: NaN, no warning.
    assert _nan_summary([[2.0, np.nan], [4.0, np.nan]]) == {"mean": 3.0, "std": 1.0}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        empty = _nan_summary([np.nan, np.nan])
    assert np.isnan(empty["mean"]) and np.isnan(empty["std"])


def test_convergence_rule_on_hand_made_curves():
    episodes = np.arange(1, 11) * 100
    curve = np.array([-10, -8, -6, -4, -2, -1, -1, -1, -1, -1.0])
    # final -1, range 9, band 0.9: inside from chunk 5 (index 5 -> episode 600).
    c = convergence(curve, episodes)
    assert c["episode"] == 600 and c["grade"] == "stable"
    late = np.array([-10, -10, -10, -10, -10, -10, -10, -10, -10, -1.0])
    assert convergence(late, episodes)["grade"] == "late"
    noisy = np.array([-1, -1, -1, -1, -1, -1, -1, -1, -1, -10.0] * 2)
    assert convergence(noisy, np.arange(1, 21))["grade"] == "unstable"
    # Flat within its noise: -10 +/- 0.5 alternating. Range 1 gives a band of 0.1, which every
    # chunk leaves; second differences are +/-2, MAD 2, sigma 1.4826 * 2 / sqrt(6) = 1.2106,
    # band 3.6316: stable from the first chunk.
    flat = -10 + 0.5 * np.array([1, -1] * 10)
    c = convergence(flat, np.arange(1, 21) * 100)
    assert c["grade"] == "stable" and c["episode"] == 100
    assert abs(c["band"] - 3.6316) < 1e-4


def test_full_torque_bound_never_above_the_controller(env):
    refs = reference_rows(env, 100)
    bound = np.asarray(refs["full_torque_bound"])
    ctrl = refs["controller"]["tracking_error"]
    assert bound.shape == (50,) and np.all(bound <= ctrl + 1e-6)
    # Bound at 1.0 m/s: from the analytic full-torque run-up (SPEC §2: about 0.33 on average).
    assert 0.3 < bound.mean() < 0.35


def test_a_dr_run_is_measured_on_the_nominal_robot(env):
    """Training randomisation (here: every chassis at twice the mass) is off on the ramp, so DR
    and non-DR rows of one table share the Controller's row and the collapse threshold."""
    cfg = C.from_dict({"randomization": {
        "enabled": True, "mass_scale": [2.0, 2.0], "friction_scale": [1, 1], "damping_scale": [1, 1],
        "inertia_scale": [1, 1], "torque_gain": [1, 1], "noise_v": [0, 0], "noise_omega": [0, 0],
        "latency_prob": 0.0}})
    te = lambda e: np.asarray(  # noqa: E731
        reference_rows(e, 10, (1.0, 2.0, 5))["controller"]["tracking_error"])
    nominal, heavy = te(nominal_env(cfg)), te(make_env(cfg))
    np.testing.assert_allclose(nominal, te(env), rtol=1e-6)
    # The Controller saturates over the first second: twice the mass, a slower run-up (+0.016).
    assert np.all(heavy > nominal + 0.01)


def test_grid_writes_every_file(tiny_grid):
    for name in ("results.json", "tables.md", "table5_2_tracking_error.png",
                 "table5_2_smoothness.png", "table5_2_torque_training.png",
                 "table5_2_reward_training.png", "table5_2_handover.png",
                 "table5_2_chatter_training.png"):
        assert (tiny_grid / name).is_file() and (tiny_grid / name).stat().st_size > 100, name
    tables = (tiny_grid / "tables.md").read_text()
    assert "| kamma |" in tables and "| kamma-il |" in tables and "| Controller |" in tables
    assert "## Hand-over" in tables and "| kamma | 0/1 | — | 0/1 | — | 1/1 | 0 |" in tables


def test_eval_json_schema(tiny_grid):
    run_dir = next((tiny_grid / "runs").iterdir())
    ev = json.loads((run_dir / "eval.json").read_text())
    n = len(ev["labels"])
    # The tiny grid's train.eval_commands=5: the ramp's ends and three steps of 0.25 m/s.
    assert n == 2 and ev["commands"] == [1.0, 1.25, 1.5, 1.75, 2.0]
    for key in ("tracking_error", "smoothness", "steady_state_error", "rise_time"):
        assert np.shape(ev[key]) == (n, 5), key
        assert np.shape(ev["controller"][key]) == (n, 5), key
    assert len(ev["full_torque_bound"]) == 5
    assert len(ev["convergence_episode"]) == n
    assert set(ev["stability"]) >= {"per_seed", "grade", "rule"}
    # The default ships averaged actors, so the trainer also rolled out the last online ones.
    for key in ("tracking_error", "smoothness", "steady_state_error"):
        assert np.shape(ev["last_actor"][key]) == (n, 5), key
    assert not np.allclose(ev["last_actor"]["tracking_error"], ev["tracking_error"])
    res = json.loads((tiny_grid / "results.json").read_text())
    assert set(res["variants"]) == {"kamma", "kamma-il"}
    # p = 1 - t/300k never reaches 0 in 8 episodes; no curriculum is at full width from the start.
    assert res["variants"]["kamma"]["handover_episode"] == [None]
    assert res["variants"]["kamma"]["handover_final_episode"] == [None]
    assert res["variants"]["kamma"]["curriculum_full_episode"] == [0]


def test_a_finished_run_without_checkpoints_evaluates_its_saved_policy(tiny_grid, tmp_path):
    """Results directories keep policy/ and drop checkpoints/: evaluating one gives what the
    trainer measured on its in-memory final state."""
    source = next((tiny_grid / "runs").iterdir())
    pruned = tmp_path / "pruned"
    shutil.copytree(source, pruned, ignore=shutil.ignore_patterns("checkpoints"))
    res = evaluate_run(pruned)
    written = json.loads((source / "eval.json").read_text())
    np.testing.assert_allclose(res["tracking_error"], written["tracking_error"], rtol=1e-5)
    assert res["iterations"] == json.loads((source / "summary.json").read_text())["iterations"]
    # The default averages the actor: the trainer also rolled out its last online actor, which
    # a run without its state no longer has.
    assert "last_actor" in written and "last_actor" not in res


def test_notebook_executes(tiny_grid):
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(ROOT / "notebooks" / "ablations.ipynb", as_version=4)
    os.environ["KAMMA_RESULTS"] = str(tiny_grid)
    os.environ["KAMMA_ROOT"] = str(ROOT)
    os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT),
                                                            os.environ.get("PYTHONPATH")]))
    try:
        NotebookClient(nb, timeout=PATIENCE_S, kernel_name="python3",
                       resources={"metadata": {"path": str(ROOT / "notebooks")}}).execute()
    finally:
        os.environ.pop("KAMMA_RESULTS")
    outputs = "".join(str(o) for c in nb.cells if c.cell_type == "code" for o in c.outputs)
    assert "kamma-il" in outputs and "Tracking error" in outputs
    assert (tiny_grid.parent / (tiny_grid.name + "-decay200") / "results.json").is_file()
