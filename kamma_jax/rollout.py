"""Look at one episode of a trained policy: speed against the command and the four wheel torques,
beside the Controller's episode on the same command; optionally a video.

    python -m kamma_jax.rollout RUN_DIR --v-cmd 1.5 --out episode.png [--video episode.mp4]

The episode is the evaluation's (`envs.episode_from_rest`: from rest, yaw command 0, no noise).
A command outside the agent's training range needs --extrapolate.
The video shows the robot at the poses integrated from the episode's speed and yaw rate (wheel
slip is not drawn), rendered offscreen by MuJoCo: MUJOCO_GL's backend if set, else EGL, else
OSMesa; it needs `pip install -e ".[video]"` for the MP4 encoder.
"""

from __future__ import annotations

import argparse
import functools
import importlib
import os
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from kamma_jax import policy as policy_lib  # noqa: E402
from kamma_jax.envs import episode_from_rest  # noqa: E402
from kamma_jax.envs.model import WHEEL_NAMES, mjcf  # noqa: E402
from kamma_jax.errors import ArgumentParser, UserError, finish, one_line, run_command  # noqa: E402

VIDEO_SIZE = (480, 640)
VIDEO_FPS = 20


def episodes(pi: policy_lib.Policy, v_cmd: float) -> dict[str, dict[str, np.ndarray]]:
    """Speed (steps,), torques (steps, 4), yaw rate (steps,) and reward (steps,) of the agent's
    and the Controller's episode from rest on `v_cmd`."""
    return jax.tree.map(np.asarray, _episodes_fn(pi.env, pi.apply, pi.cfg.robot.episode_steps)(
        pi.params, jnp.float32(v_cmd)))


@functools.cache
def _episodes_fn(env: Any, apply: Callable[[Any, jax.Array], jax.Array], steps: int) -> Callable:
    """Jitted (params, v_cmd) -> both episodes; one compilation per policy, any command."""
    @jax.jit
    def both(params, v):
        acts = {"agent": lambda obs: apply(params, obs), "controller": env.expert_action}
        return {name: episode_from_rest(env, act, v, steps)._asdict()
                for name, act in acts.items()}

    return both


def figure(eps: dict[str, dict[str, np.ndarray]], v_cmd: float, dt: float, title: str,
           path: Path) -> None:
    """Three panels over time: speeds and the command; the agent's and the Controller's torques."""
    t = dt * np.arange(1, len(eps["agent"]["speed"]) + 1)
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    err = {k: np.mean(np.abs(v_cmd - e["speed"])) for k, e in eps.items()}
    axes[0].axhline(v_cmd, color="0.5", ls=":", lw=1.5, label=f"command {v_cmd:g} m/s")
    axes[0].plot(t, eps["agent"]["speed"], color="C0", lw=2,
                 label=f"agent (tracking error {err['agent']:.3f} m/s)")
    axes[0].plot(t, eps["controller"]["speed"], "k--", lw=1.5,
                 label=f"Controller ({err['controller']:.3f} m/s)")
    axes[0].set_ylabel("forward speed (m/s)")
    for ax, who in zip(axes[1:], ("agent", "controller"), strict=True):
        for i, wheel in enumerate(WHEEL_NAMES):
            ax.plot(t, eps[who]["torques"][:, i], color=f"C{i + 1}", label=wheel)
        ax.set_ylabel(f"{'agent' if who == 'agent' else 'Controller'} torque (N·m)")
    axes[1].legend(fontsize=8, ncol=4)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("time (s)")
    axes[0].set_title(title, fontsize=10)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def poses(speed: np.ndarray, yaw_rate: np.ndarray, dt: float, wheel_radius: float,
          fps: int) -> np.ndarray:
    """Per video frame (x, y, heading, wheel angle), integrated from rest at the origin."""
    t = dt * np.arange(len(speed) + 1)
    heading = np.concatenate([[0.0], np.cumsum(yaw_rate * dt)])
    x = np.concatenate([[0.0], np.cumsum(speed * np.cos(heading[1:]) * dt)])
    y = np.concatenate([[0.0], np.cumsum(speed * np.sin(heading[1:]) * dt)])
    angle = np.concatenate([[0.0], np.cumsum(speed / wheel_radius * dt)])
    frames = np.arange(0.0, t[-1] + 1e-9, 1.0 / fps)
    return np.stack([np.interp(frames, t, q) for q in (x, y, heading, angle)], axis=-1)


def _gl_context(width: int, height: int) -> Any:
    """An offscreen OpenGL context: MUJOCO_GL's backend if set, else EGL, then OSMesa."""
    chosen = os.environ.get("MUJOCO_GL")
    errors = []
    for name in [chosen] if chosen else ["egl", "osmesa"]:
        try:
            ctx = importlib.import_module(f"mujoco.{name}").GLContext(width, height)
            ctx.make_current()
            return ctx
        except Exception as err:  # a missing library surfaces as many types
            errors.append(f"{name}: {type(err).__name__}: {one_line(err)}")
    raise UserError("--video needs an offscreen OpenGL and none could be opened ("
                    + "; ".join(errors) + "); install EGL (apt-get install libegl1 "
                    "libgl1-mesa-dri) or OSMesa (libosmesa6), or set MUJOCO_GL; the figure was "
                    "written")


def _scene_model(robot: Any) -> Any:
    """The env's MuJoCo model with a checkered floor and a light, for the video only."""
    import mujoco

    spec = mujoco.MjSpec.from_string(mjcf(robot))
    spec.add_texture(name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, rgb1=[0.3, 0.35, 0.4],
                     rgb2=[0.2, 0.25, 0.3], width=256, height=256)
    material = spec.add_material(name="grid", texrepeat=[1, 1], texuniform=True)
    material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    spec.geom("floor").material = "grid"
    spec.worldbody.add_light(pos=[0, 0, 8], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    return spec.compile()


def video(pi: policy_lib.Policy, ep: dict[str, np.ndarray], path: Path) -> None:
    """Render the agent's episode to an MP4, the camera following the robot."""
    try:
        import imageio.v3 as iio
        import imageio_ffmpeg  # noqa: F401  (the encoder imageio writes MP4 with)
    except ImportError:
        raise UserError('--video needs imageio and imageio-ffmpeg: pip install -e ".[video]"; '
                        "the figure was written") from None
    import mujoco

    height, width = VIDEO_SIZE
    ctx = _gl_context(width, height)
    model = _scene_model(pi.cfg.robot)
    data = mujoco.MjData(model)
    scene = mujoco.MjvScene(model, maxgeom=1000)
    for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION):
        scene.flags[flag] = False  # software GL renders them 10x slower than the rest
    mjr = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
    mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, mjr)
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    camera.trackbodyid = model.body("chassis").id
    camera.distance, camera.elevation, camera.azimuth = 2.5, -20.0, 135.0
    rect = mujoco.MjrRect(0, 0, width, height)
    frames = []
    wheels = [model.joint(w).qposadr[0] for w in WHEEL_NAMES]
    for x, y, heading, angle in poses(ep["speed"], ep["yaw_rate"], pi.cfg.robot.control_dt,
                                      pi.cfg.robot.wheel_radius, VIDEO_FPS):
        data.qpos[:] = model.qpos0
        data.qpos[:2] = x, y
        data.qpos[3:7] = np.cos(heading / 2), 0.0, 0.0, np.sin(heading / 2)
        data.qpos[wheels] = angle
        mujoco.mj_forward(model, data)
        mujoco.mjv_updateScene(model, data, mujoco.MjvOption(), None, camera,
                               mujoco.mjtCatBit.mjCAT_ALL, scene)
        mujoco.mjr_render(rect, scene, mjr)
        pixels = np.empty((height, width, 3), np.uint8)
        mujoco.mjr_readPixels(pixels, None, rect, mjr)
        frames.append(np.flipud(pixels))
    ctx.free()
    with warnings.catch_warnings():  # the encoder is a subprocess; JAX warns about any fork
        warnings.filterwarnings("ignore", message="os.fork", category=RuntimeWarning)
        iio.imwrite(path, np.stack(frames), fps=VIDEO_FPS, codec="libx264", macro_block_size=16)


def main(argv: list[str] | None = None) -> int:
    ap = ArgumentParser(prog="python -m kamma_jax.rollout", description=__doc__,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run_dir", help="a finished run directory (it has policy/)")
    ap.add_argument("--v-cmd", type=float, default=1.5, help="commanded speed in m/s (default 1.5)")
    ap.add_argument("--agent", default="0", help="agent index or label (default 0)")
    ap.add_argument("--out", default="episode.png", help="figure file (default episode.png)")
    ap.add_argument("--video", help="also render the agent's episode to this .mp4")
    ap.add_argument("--extrapolate", action="store_true",
                    help="allow a command outside the agent's training range (as the shift "
                         "suite's 0.5-2.5 m/s ramp does)")
    args = ap.parse_args(argv)
    out, mp4 = Path(args.out), Path(args.video) if args.video else None
    formats = plt.figure().canvas.get_supported_filetypes()
    plt.close("all")
    if out.suffix.lstrip(".").lower() not in formats:
        raise UserError(f"--out {out}: unknown figure format {out.suffix!r}; use one of "
                        f"{', '.join('.' + f for f in sorted(formats))}")
    if mp4 is not None and mp4.suffix.lower() != ".mp4":
        raise UserError(f"--video {mp4}: the video is written as MP4; name it *.mp4")
    pi = policy_lib.load(args.run_dir, int(args.agent) if args.agent.isdigit() else args.agent)
    task = pi.cfg.task
    if not (args.extrapolate or task.v_cmd_low <= args.v_cmd <= task.v_cmd_high):
        raise UserError(f"--v-cmd {args.v_cmd:g} is outside the commands this agent was trained "
                        f"on ({task.v_cmd_low:g} to {task.v_cmd_high:g} m/s); pass --extrapolate "
                        "to look at it there")
    print(f"simulating {pi.label} and the Controller at {args.v_cmd:g} m/s (compiles first)…",
          file=sys.stderr)
    eps = episodes(pi, args.v_cmd)
    figure(eps, args.v_cmd, pi.cfg.robot.control_dt,
           f"{pi.label} ({Path(args.run_dir).name}), episode from rest at {args.v_cmd:g} m/s", out)
    print(f"wrote {out}")
    if mp4 is not None:
        print(f"rendering {mp4}…", file=sys.stderr)
        video(pi, eps["agent"], mp4)
        print(f"wrote {mp4}")
    return 0


if __name__ == "__main__":
    finish(run_command(main))
