"""Exported policies (ONNX graph, numpy function) act exactly as the loaded JAX policy."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from kamma_jax import export, policy
from kamma_jax.errors import run_command
from kamma_jax.numpy_policy import load as load_numpy

LEARNERS = ("d4", "d1", "fine")
# The jitted policy's own float32 error, N·m: near the std floor its normalised inputs reach
# thousands, so rounding moves a torque by ~1e-5 (1.1e-5 seen against numpy's float64).
FLOAT32_ERROR = 3e-5


@pytest.fixture(scope="module")
def run_dir(tiny_mixed_run) -> Path:
    return tiny_mixed_run


@pytest.fixture
def learner_run(request, agent) -> Path:
    """The run holding `agent`: the mixed 4D / 1D run (normalised observations alone), or the
    one with fine inputs."""
    return request.getfixturevalue("tiny_fine_run" if agent == "fine" else "tiny_mixed_run")


@pytest.fixture(scope="module")
def observations() -> np.ndarray:
    """Observations of the trained task (yaw command 0: its normalising std sits at the 1e-3
    floor), around the operating range and far outside it (saturated torques)."""
    rng = np.random.default_rng(0)
    obs = rng.normal(0.0, 1.0, (64, 6)) * [0.5, 0, 0.5, 0.2, 2.0, 1.0] + [1.5, 0, 0.5, 0, 0, 0]
    return np.vstack([obs, 10.0 * rng.normal(size=(8, 6)) * [1, 0, 1, 1, 1, 1]]).astype(np.float32)


@pytest.mark.parametrize("agent", LEARNERS)
def test_numpy_and_onnx_policies_equal_the_jax_policy(learner_run, tmp_path, observations, agent):
    run_dir, label = learner_run, f"{agent}/seed0"
    expected = policy.load(run_dir, agent=label).act(observations)
    files = export.export(run_dir, tmp_path, agent=label)
    act = load_numpy(tmp_path / "policy.npz")
    np.testing.assert_allclose(act(observations), expected, atol=FLOAT32_ERROR)
    np.testing.assert_allclose(act(observations[3]), expected[3], atol=FLOAT32_ERROR)
    if agent == "d1":  # one slot drives all four wheels
        np.testing.assert_array_equal(expected, expected[:, :1].repeat(4, axis=1))
    assert expected.min() >= 0.0 and expected.max() <= 3.0
    info = json.loads((tmp_path / "policy.json").read_text())
    assert info["control_hz"] == 10 and info["agent"] == label
    assert [f["name"] for f in info["observation"]] == ["v_cmd", "omega_cmd", "e_v", "e_omega",
                                                         "a_v", "a_omega"]

    ort = pytest.importorskip("onnxruntime")
    assert tmp_path / "policy.onnx" in files
    session = ort.InferenceSession(str(tmp_path / "policy.onnx"))
    np.testing.assert_allclose(session.run(None, {"obs": observations})[0], expected,
                               atol=FLOAT32_ERROR)
    np.testing.assert_allclose(session.run(None, {"obs": observations[3]})[0], expected[3],
                               atol=FLOAT32_ERROR)


def test_export_command_names_a_missing_agent(run_dir, tmp_path, capsys):
    assert run_command(lambda: export.main([str(run_dir), "--out", str(tmp_path),
                                            "--agent", "nobody"])) == 2
    assert "d4/seed0, d1/seed0" in capsys.readouterr().err


def test_metadata_lists_the_extra_inputs_in_order_with_units():
    from types import SimpleNamespace

    from kamma_jax.envs import RobotParams, TaskParams

    task = TaskParams(obs_torques=True, obs_error_integral=True, error_integral_band=0.1)
    pi = SimpleNamespace(label="a", cfg=SimpleNamespace(task=task, robot=RobotParams()))
    meta = export.metadata(pi, Path("run"), [])
    assert [(o["name"], o["unit"]) for o in meta["observation"]][5:] == [
        ("a_omega", "rad/s^2"), ("torque_fl", "N*m"), ("torque_rl", "N*m"), ("torque_fr", "N*m"),
        ("torque_rr", "N*m"), ("int_e_v", "m"), ("int_e_omega", "rad")]
    assert meta["error_integral"] == {"band": 0.1, "limit": 0.5}
    plain = SimpleNamespace(label="a", cfg=SimpleNamespace(task=TaskParams(), robot=RobotParams()))
    assert "error_integral" not in export.metadata(plain, Path("run"), [])
