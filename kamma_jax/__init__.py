"""kamma_jax: DDPG with expert guidance (KA-DDPG, KAMMA) for skid-steer wheel torques on MJX.

Importing the package imports MuJoCo MJX once with its "Failed to import warp" notices silenced:
the optional warp backend is not used here, and the notices only confused every command's output.
"""

import contextlib
import io

with contextlib.redirect_stdout(io.StringIO()):
    import mujoco.mjx  # noqa: F401
