"""The policy loader, the rollout command and re-running a grid, on the tiny grid's run."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from kamma_jax import grid, policy, rollout
from kamma_jax.envs import torques_to_action
from kamma_jax.errors import UserError, run_command
from kamma_jax.evaluate import agent_rows, run_ramp


@pytest.fixture(scope="module")
def run_dir(tiny_grid) -> Path:
    return next((tiny_grid / "runs").iterdir())


@pytest.fixture(scope="module")
def policies(run_dir) -> dict[str, policy.Policy]:
    labels = json.loads((run_dir / "eval.json").read_text())["labels"]
    return {label: policy.load(run_dir, agent=label) for label in labels}


def test_loaded_policies_reproduce_eval_json(run_dir, policies):
    """The evaluation run again on the loader's policies (stacked in eval.json's agent order)
    gives eval.json's per-episode tracking errors and smoothness (a function of the applied
    torques): the loader restores exactly the parameters, normaliser and layout evaluated."""
    import jax
    import jax.numpy as jnp

    ev = json.loads((run_dir / "eval.json").read_text())
    pis = [policies[label] for label in ev["labels"]]
    params = jax.tree.map(lambda *xs: jnp.stack(xs), *[pi.params for pi in pis])
    [rows] = agent_rows(pis[0].env, pis[0].apply, [params], pis[0].cfg.robot.episode_steps,
                      run_ramp(pis[0].cfg))
    for key in ("tracking_error", "smoothness"):
        np.testing.assert_allclose(rows[key], ev[key], rtol=1e-6, err_msg=key)


def test_cpu_rollout_in_blocks_keeps_every_agent_in_its_place(run_dir, policies, monkeypatch):
    """On the CPU many agents roll out in blocks (evaluate.CPU_EPISODES_PER_BLOCK: jaxlib
    0.10.2's batched Cholesky hangs on large batches). Agents a, b, a in blocks of two (one block
    and a remainder of one) give eval.json's rows of a, b, a."""
    import jax
    import jax.numpy as jnp

    from kamma_jax import evaluate

    ev = json.loads((run_dir / "eval.json").read_text())
    pis = [policies[label] for label in ev["labels"]]
    assert len(pis) == 2
    ramp = run_ramp(pis[0].cfg)
    monkeypatch.setattr(evaluate, "CPU_EPISODES_PER_BLOCK", 2 * ramp[2])
    params = jax.tree.map(lambda *xs: jnp.stack(xs), *[pi.params for pi in pis + pis[:1]])
    [rows] = agent_rows(pis[0].env, pis[0].apply, [params], pis[0].cfg.robot.episode_steps, ramp)
    np.testing.assert_allclose(rows["tracking_error"],
                               np.asarray(ev["tracking_error"])[[0, 1, 0]], rtol=1e-6)


def test_act_gives_the_torques_the_env_applies(policies, env, env_reset_to, env_step):
    import jax

    pi = next(iter(policies.values()))
    states = [env_reset_to(jax.random.PRNGKey(s), np.array([v, 0.0], np.float32))
              for s, v in enumerate((1.0, 1.5, 2.0))]
    obs = np.stack([np.asarray(s.obs) for s in states])
    obs[:, 2] -= np.array([0.3, -0.2, 0.1])  # not at rest: some speed error
    torques = pi.act(obs)
    assert torques.shape == (3, 4)
    robot = pi.cfg.robot
    assert np.all((torques >= robot.torque_min) & (torques <= robot.torque_max))
    for s, o, t in zip(states, obs, torques, strict=True):
        np.testing.assert_allclose(pi.act(o), t, rtol=1e-6)  # one observation = its batch row
        applied = env_step(s.replace(obs=o), np.asarray(torques_to_action(t, robot, 4)))
        np.testing.assert_allclose(np.asarray(applied.info["torques"]), t, atol=1e-5)


def test_policy_load_errors_name_the_agent_and_the_fix(run_dir, tmp_path):
    with pytest.raises(UserError, match=r"agent 'nope' is not in this run; its agents are "
                                        r"kamma/seed20, kamma-il/seed20"):
        policy.load(run_dir, agent="nope")
    unfinished = tmp_path / "unfinished"
    shutil.copytree(run_dir, unfinished, ignore=shutil.ignore_patterns("policy"))
    with pytest.raises(UserError, match=rf"{unfinished} has no saved policy yet"):
        policy.load(unfinished)


def test_rollout_command_writes_the_figure_and_the_video(run_dir, tmp_path, capsys):
    # 2.2 m/s is above the training commands (1 to 2 m/s): refused unless asked for.
    png, mp4 = tmp_path / "episode.png", tmp_path / "episode.mp4"
    args = [str(run_dir), "--v-cmd", "2.2", "--agent", "kamma-il/seed20", "--out", str(png)]
    assert run_command(lambda: rollout.main(args)) == 2 and not png.exists()
    assert capsys.readouterr().err.strip() == (
        "error: --v-cmd 2.2 is outside the commands this agent was trained on (1 to 2 m/s); "
        "pass --extrapolate to look at it there")
    code = run_command(lambda: rollout.main([*args, "--extrapolate", "--video", str(mp4)]))
    assert code == 0, capsys.readouterr().err
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    import imageio.v3 as iio

    frames = iio.imread(mp4)
    assert frames.shape == (10 * rollout.VIDEO_FPS + 1, *rollout.VIDEO_SIZE, 3)
    assert frames.std() > 10  # a lit scene, not a blank frame


def test_a_dr_policy_rolls_out_on_the_evaluated_robot(run_dir, tmp_path):
    """The run's config edited to train under DR (every chassis at twice the mass): its policy's
    rollout is on the nominal robot the ramp measured, so the Controller's episode at 1.5 m/s
    tracks exactly as in eval.json (on the heavy robot it would lag: +0.01 m/s,
    tests/test_evaluate_grid.py)."""
    import yaml

    run = tmp_path / "dr"
    shutil.copytree(run_dir, run)
    variants = yaml.safe_load((run / "variants.yaml").read_text())
    for v in variants:
        v["config"]["randomization"].update(
            enabled=True, mass_scale=[2.0, 2.0], friction_scale=[1, 1], damping_scale=[1, 1],
            inertia_scale=[1, 1], torque_gain=[1, 1], noise_v=[0, 0], noise_omega=[0, 0],
            latency_prob=0.0)
    (run / "variants.yaml").write_text(yaml.safe_dump(variants, sort_keys=False))
    pi = policy.load(run)
    assert pi.cfg.randomization.enabled
    ev = json.loads((run / "eval.json").read_text())
    speed = rollout.episodes(pi, 1.5)["controller"]["speed"]
    np.testing.assert_allclose(np.mean(np.abs(1.5 - speed)),
                               ev["controller"]["tracking_error"][0][ev["commands"].index(1.5)],
                               rtol=1e-5)


def test_rollout_video_without_offscreen_gl_says_so(run_dir, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "nogl")
    png = tmp_path / "episode.png"
    code = run_command(lambda: rollout.main([str(run_dir), "--out", str(png), "--video",
                                             str(tmp_path / "e.mp4")]))
    err = capsys.readouterr().err.splitlines()[-1]
    assert code == 2 and png.is_file()
    assert err.startswith("error: --video needs an offscreen OpenGL and none could be opened "
                          "(nogl: ModuleNotFoundError: No module named 'mujoco.nogl'); install EGL")
    assert err.endswith("or set MUJOCO_GL; the figure was written")


def test_grid_rerun_reuses_finished_runs_and_finishes_an_interrupted_one(tiny_grid, tmp_path,
                                                                          capsys):
    out = tmp_path / "grid"
    shutil.copytree(tiny_grid, out)
    run = next((out / "runs").iterdir())
    before = (run / "eval.json").read_bytes()
    summary = json.loads((run / "summary.json").read_text())
    (run / "summary.json").write_text(json.dumps({**summary, "device": "NVIDIA H200"}))
    finished = {p: p.stat().st_mtime_ns for p in run.rglob("*") if p.is_file()}
    assert grid.main(["tiny", "--out", str(out), "--no-progress"]) == 0
    assert {p: p.stat().st_mtime_ns for p in run.rglob("*") if p.is_file()} == finished
    # The pack is marked reused and keeps the times its first run measured.
    first, again = (json.loads((d / "results.json").read_text())["packs"] for d in (tiny_grid, out))
    assert [p["reused"] for p in first] == [False] and [p["reused"] for p in again] == [True]
    assert again[0]["train_s"] == first[0]["train_s"] > 0
    # Only the tables were made again: the grid's wall time and device stay the first run's.
    r_first, r_again = (json.loads((d / "results.json").read_text()) for d in (tiny_grid, out))
    assert r_again["wall_s"] == r_first["wall_s"] > 0 and r_again["device"] == r_first["device"]
    assert again[0]["wall_s"] == first[0]["wall_s"] > 0
    # The training device is the pack's own, not the one that re-read it.
    assert (first[0]["trained_on"], again[0]["trained_on"]) == ("cpu", "NVIDIA H200")
    assert "(trained earlier on NVIDIA H200, reused)" in capsys.readouterr().out
    # As if stopped while writing the policy: the final checkpoint and eval.json are there.
    eval_mtime = (run / "eval.json").stat().st_mtime_ns
    shutil.rmtree(run / "policy")
    (run / "summary.json").unlink()
    assert grid.main(["tiny", "--out", str(out), "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert "compiling" not in err and "evaluating" not in err  # nothing trained or evaluated again
    assert (run / "eval.json").stat().st_mtime_ns == eval_mtime and (run / "summary.json").is_file()
    assert (run / "eval.json").read_bytes() == before
    assert policy.load(run, agent=1).act([1.5, 0.0, 1.5, 0.0, 0.0, 0.0]).shape == (4,)
    code = run_command(lambda: grid.main(["tiny", "--out", str(out), "--episodes", "4"]))
    assert code == 2
    assert capsys.readouterr().err == (f"error: resume {run}: train.episodes 4 is shorter than "
                                       "the saved run's 8\n")
    # A summary.json written by hand without what the grid reads: one line naming it.
    cut = json.loads((run / "summary.json").read_text())
    del cut["chunks"]
    (run / "summary.json").write_text(json.dumps(cut))
    assert run_command(lambda: grid.main(["tiny", "--out", str(out), "--no-progress"])) == 2
    assert capsys.readouterr().err.startswith(f"error: {run / 'summary.json'} lacks 'chunks' (")


@pytest.mark.parametrize("stored, fine", [("small-cpu-upd32", 0.0), ("small-cpu-upd32-fine10", 10.0)])
def test_stored_runs_load_with_the_inputs_they_trained_with(stored, fine):
    """results/small-cpu-upd32 was written before `agent.fine_inputs` existed (its configs lack
    the field) and trained on normalised observations only; the fine10 run stored 10. Each
    policy restores into networks of its own input width (6 or 12), or orbax refuses."""
    pi = policy.load(Path(__file__).parents[1] / "results" / stored / "runs" / "pack0-default")
    assert pi.cfg.agent.fine_inputs == fine
    width = pi.params[0].actor["params"]["MLP_0"]["Dense_0"]["kernel"].shape[0]
    assert width == (12 if fine else 6)
