"""kamma_jax: DDPG with expert guidance (KA-DDPG, KAMMA) for skid-steer wheel torques on MJX.

The robot and its task are `kamma_jax.envs`, the repository's top-level envs/: an install maps
it there (pyproject.toml); a checkout used without installing (PYTHONPATH=.) maps it here.

Importing the package imports MuJoCo MJX once with its "Failed to import warp" notices silenced:
the optional warp backend is not used here, and the notices only confused every command's output.
"""

import contextlib
import importlib.util
import io
import sys
from pathlib import Path

with contextlib.redirect_stdout(io.StringIO()):
    import mujoco.mjx  # noqa: F401

if importlib.util.find_spec(f"{__name__}.envs") is None:
    _spec = importlib.util.spec_from_file_location(
        f"{__name__}.envs", Path(__file__).resolve().parent.parent / "envs" / "__init__.py")
    _envs = importlib.util.module_from_spec(_spec)
    sys.modules[_spec.name] = _envs
    _spec.loader.exec_module(_envs)
