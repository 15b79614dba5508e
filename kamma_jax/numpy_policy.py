"""A trained policy in plain numpy, for robot targets without JAX or an ONNX runtime.

    from kamma_jax.numpy_policy import load
    act = load("export/policy.npz")
    act([1.5, 0.0, 1.5, 0.0, 0.0, 0.0])     # -> 4 torques [fl, rl, fr, rr] in N·m

Needs only numpy; the file is what `python -m kamma_jax.export` writes. Copy this module alone
onto the robot if the package is not installed there.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np


def torques(w: dict[str, np.ndarray], obs: np.ndarray) -> np.ndarray:
    """Wheel torques (..., 4) in N·m for observations (..., 6, or wider: policy.json) from `w`.

    Computed in float64: near the std floor the normalised inputs reach thousands, where float32
    rounding in another order than XLA's moves a torque by 1e-5 N·m; float64 stays within the
    jitted policy's own float32 error of the exact function (every operation meets the float64
    observations, so numpy promotes the float32 weights)."""
    obs = np.asarray(obs, np.float64)
    x = (obs - w["obs_mean"]) / w["obs_std"]
    fine = float(w.get("fine_inputs", 0.0))  # files exported before the field have none
    if fine > 0:
        x = np.concatenate([x, np.tanh(fine * obs / w["obs_std"])], -1)
    for i in range(int(w["hidden_layers"])):
        x = x @ w[f"kernel_{i}"] + w[f"bias_{i}"]
        x = np.where(x > 0, x, np.expm1(np.minimum(x, 0)))  # ELU
    z = x @ w["kernel_out"] + w["bias_out"]
    u = 0.5 * (1.0 + np.tanh(0.5 * z)) * w["slot_mask"]  # sigmoid (no overflow): slots in [0, 1]
    low, high = w["torque_min"], w["torque_max"]
    return np.clip(low + (u @ w["embed"]) * (high - low), low, high).astype(np.float32)


def load(path: str | Path) -> Callable[[np.ndarray], np.ndarray]:
    """obs (6,) or (n, 6) (or wider: policy.json) -> torques (4,) or (n, 4) in N·m, from policy.npz."""
    with np.load(path) as f:
        w = {k: f[k] for k in f.files}
    return lambda obs: torques(w, obs)
