"""Typed, validated parameters of the skid-steer robot and its tracking task (SPEC §2–§4)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field


def documented(text: str, **kw):
    """A dataclass field whose `help` metadata documents it (shown by `train.py --help`)."""
    return field(metadata={"help": text}, **kw)


_doc = documented


@dataclass(frozen=True)
class RobotParams:
    """Physical robot and simulation settings; defaults are thesis Table 4.1 and SPEC §2."""

    mass: float = _doc("total vehicle mass m in kg, wheels included", default=25.0)
    track_width: float = _doc("track width B in m (left to right wheel centres)", default=0.5)
    front_axle: float = _doc("front axle to CG distance L_f in m", default=0.2075)
    rear_axle: float = _doc("rear axle to CG distance L_r in m", default=0.2075)
    wheel_radius: float = _doc("wheel radius R in m", default=0.1175)
    wheel_mass: float = _doc("mass of each wheel body in kg (part of `mass`)", default=0.5)
    yaw_inertia: float = _doc("yaw inertia about the CG J in kg m^2, wheels included", default=1.05)
    wheel_inertia: float = _doc(
        "wheel rotation inertia j in kg m^2, modelled as joint armature", default=0.85
    )
    friction: float = _doc("Coulomb friction coefficient of floor and wheels", default=0.85)
    wheel_damping: float = _doc(
        "viscous wheel-joint damping in N m s/rad (bearing and motor losses; see PHYSICS.md)",
        default=0.04,
    )
    torque_min: float = _doc("lowest wheel torque T_min in N m", default=0.0)
    torque_max: float = _doc("highest wheel torque T_max in N m", default=3.0)
    physics_hz: int = _doc("physics rate in Hz (MuJoCo timestep = 1/physics_hz)", default=600)
    control_hz: int = _doc("control rate in Hz; physics_hz must be a multiple of it", default=10)
    episode_steps: int = _doc("control steps per episode before truncation", default=100)
    wheel_geom: str = _doc("wheel collision shape: 'sphere' (1 contact) or 'cylinder' (3)", default="sphere")
    friction_cone: str = _doc(
        "contact friction cone: 'elliptic' (isotropic Coulomb, heading-independent) or 'pyramidal' "
        "(MuJoCo's default, anisotropic once sliding; see PHYSICS.md)", default="elliptic"
    )
    solver_iterations: int = _doc("Newton solver iterations per physics step", default=4)
    ls_iterations: int = _doc("line-search iterations per solver iteration", default=8)
    arena_half_size: float = _doc("episode terminates when |x| or |y| exceeds this, in m", default=50.0)
    flip_cos: float = _doc(
        "episode terminates when the chassis up-axis z component falls below this", default=0.5
    )

    def __post_init__(self) -> None:
        positive = (
            "mass track_width front_axle rear_axle wheel_radius wheel_mass yaw_inertia "
            "wheel_inertia friction physics_hz control_hz episode_steps solver_iterations "
            "ls_iterations arena_half_size"
        ).split()
        for name in positive:
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise ValueError(f"robot.{name} must be a positive finite number, got {value!r}")
        if self.wheel_damping < 0:
            raise ValueError(f"robot.wheel_damping must be >= 0, got {self.wheel_damping!r}")
        if self.torque_min >= self.torque_max:
            raise ValueError(
                f"robot.torque_min ({self.torque_min}) must be below robot.torque_max "
                f"({self.torque_max})"
            )
        if self.physics_hz % self.control_hz:
            raise ValueError(
                f"robot.physics_hz ({self.physics_hz}) must be a multiple of robot.control_hz "
                f"({self.control_hz})"
            )
        if 4 * self.wheel_mass >= self.mass:
            raise ValueError(
                f"robot.wheel_mass ({self.wheel_mass}) x 4 must be below robot.mass ({self.mass})"
            )
        if self.chassis_yaw_inertia <= 0:
            raise ValueError(
                f"robot.yaw_inertia ({self.yaw_inertia}) is too small for the wheel masses at "
                "their positions; raise it or lower robot.wheel_mass"
            )
        if self.wheel_geom not in ("sphere", "cylinder"):
            raise ValueError(
                f"robot.wheel_geom must be 'sphere' or 'cylinder', got {self.wheel_geom!r}"
            )
        if self.friction_cone not in ("elliptic", "pyramidal"):
            raise ValueError(
                f"robot.friction_cone must be 'elliptic' or 'pyramidal', got {self.friction_cone!r}"
            )
        if not -1.0 <= self.flip_cos < 1.0:
            raise ValueError(f"robot.flip_cos must lie in [-1, 1), got {self.flip_cos!r}")

    @property
    def substeps(self) -> int:
        """Physics steps per control step."""
        return self.physics_hz // self.control_hz

    @property
    def control_dt(self) -> float:
        """Seconds per control step."""
        return 1.0 / self.control_hz

    @property
    def chassis_yaw_inertia(self) -> float:
        """Chassis Izz so that the whole robot has `yaw_inertia` about its CG."""
        lever2 = (self.track_width / 2) ** 2 + ((self.front_axle + self.rear_axle) / 2) ** 2
        return self.yaw_inertia - 4 * self.wheel_mass * lever2


@dataclass(frozen=True)
class TaskParams:
    """Command, observation and reward of the tracking task (SPEC §3) and the expert (§4)."""

    action_dim: int = _doc("action space: 1 (all wheels), 2 (left, right) or 4 (per wheel)", default=4)
    w_track: float = _doc("reward weight of e_v^2 + k_omega e_omega^2", default=25.0)
    k_omega: float = _doc("relative weight of the yaw-rate error in the tracking term", default=5.0)
    w_acc: float = _doc("reward weight of a_v^2 + a_omega^2", default=0.02)
    w_torque: float = _doc("reward weight of the sum of squared wheel torques", default=0.09)
    bonus: float = _doc("reward bonus b when both errors are inside their tolerances", default=0.2)
    eps_v: float = _doc("velocity tolerance of the bonus in m/s", default=0.01)
    eps_omega: float = _doc("yaw-rate tolerance of the bonus in rad/s", default=0.01)
    v_cmd_low: float = _doc("lowest commanded speed in m/s when reset samples the command", default=1.0)
    v_cmd_high: float = _doc("highest commanded speed in m/s when reset samples the command", default=2.0)
    omega_cmd: float = _doc("commanded yaw rate in rad/s when reset samples the command", default=0.0)
    expert_kp: float = _doc("expert speed gain K_p (eq. 4.1)", default=0.035)
    expert_komega: float = _doc("expert yaw gain K_omega (eq. 4.1)", default=0.665)
    obs_noise_v: float = _doc("std of Gaussian noise on the observed speed in m/s", default=0.0)
    obs_noise_omega: float = _doc("std of Gaussian noise on the observed yaw rate in rad/s", default=0.0)
    obs_torques: bool = _doc(
        "append the previous control step's commanded wheel torques [fl, rl, fr, rr] in N·m to the "
        "observation (10 inputs instead of SPEC §3's 6; 0 at the first step): a policy can then act "
        "incrementally, T = T_prev + k e, and settle on the command under any wheel damping, "
        "which a memoryless policy cannot tell at cruise; off in the thesis presets", default=False)
    obs_error_integral: bool = _doc(
        "append the running integrals of the observed errors, sum of e_v·dt in m and of e_omega·dt "
        "in rad since the episode start, to the observation (after the torques if both): with it "
        "a policy can act as a PI controller and settle on the command under physics it cannot "
        "see at cruise; off in the thesis presets", default=False)
    error_integral_band: float = _doc(
        "anti-windup: an error adds to its integral only while its magnitude is below this, in m/s "
        "for e_v and rad/s for e_omega, so spin-up does not wind the integral up", default=0.2)
    error_integral_limit: float = _doc(
        "anti-windup: each integral is clipped to +/- this, in m and rad", default=0.5)

    def __post_init__(self) -> None:
        if self.action_dim not in (1, 2, 4):
            raise ValueError(f"task.action_dim must be 1, 2 or 4, got {self.action_dim!r}")
        for name in ("w_track", "k_omega", "w_acc", "w_torque", "bonus", "eps_v", "eps_omega",
                     "expert_kp", "expert_komega", "obs_noise_v", "obs_noise_omega",
                     "error_integral_band", "error_integral_limit"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise ValueError(f"task.{name} must be a finite number >= 0, got {value!r}")
        for name in ("obs_torques", "obs_error_integral"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"task.{name} must be true or false, got {getattr(self, name)!r}")
        if self.v_cmd_low > self.v_cmd_high:
            raise ValueError(
                f"task.v_cmd_low ({self.v_cmd_low}) must not exceed task.v_cmd_high ({self.v_cmd_high})"
            )



Range = tuple[float, float]
"""A closed interval (low, high) that a per-env value is drawn from, uniformly."""


@dataclass(frozen=True)
class Randomization:
    """Domain randomisation (SPEC §9): per-env physics and sensing drawn uniformly at every
    episode start from the reset key. Off by default; off means the nominal robot, bit for bit.
    Scales multiply the `RobotParams` value. The default ranges are ours."""

    enabled: bool = _doc("draw the ranges below at every reset (off: nominal robot)", default=False)
    mass_scale: Range = _doc(
        "factor on the chassis mass and inertia (wheel bodies and armature unchanged)", default=(0.8, 1.2)
    )
    friction_scale: Range = _doc("factor on the floor and wheel friction coefficient", default=(0.7, 1.1))
    damping_scale: Range = _doc("factor on the wheel-joint viscous damping", default=(0.5, 1.5))
    inertia_scale: Range = _doc("factor on the wheel rotation inertia (armature)", default=(0.8, 1.2))
    torque_gain: Range = _doc(
        "motor gain g: the wheel receives g x the commanded torque (may exceed torque_max)",
        default=(0.9, 1.1),
    )
    noise_v: Range = _doc(
        "std of extra Gaussian noise on the observed speed in m/s (adds to task.obs_noise_v in "
        "quadrature)", default=(0.0, 0.02)
    )
    noise_omega: Range = _doc(
        "std of extra Gaussian noise on the observed yaw rate in rad/s (adds to "
        "task.obs_noise_omega in quadrature)", default=(0.0, 0.02)
    )
    latency_prob: float = _doc(
        "probability that an episode runs with one control step of action latency (the torque "
        "applied at step t is the action of step t-1; nothing is applied at the first step)",
        default=0.25,
    )

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            raise ValueError(f"randomization.enabled must be true or false, got {self.enabled!r}")
        positive = ("mass_scale", "friction_scale", "inertia_scale", "torque_gain")
        for name in positive + ("damping_scale", "noise_v", "noise_omega"):
            value = getattr(self, name)
            if (not isinstance(value, tuple) or len(value) != 2
                    or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in value)):
                raise ValueError(f"randomization.{name} must be a (low, high) pair of finite numbers, "
                                 f"got {value!r}")
            low, high = value
            if low > high:
                raise ValueError(f"randomization.{name}: low ({low}) must not exceed high ({high})")
            if name in positive and low <= 0:
                raise ValueError(f"randomization.{name} must be positive, got low = {low}")
            if low < 0:
                raise ValueError(f"randomization.{name} must be >= 0, got low = {low}")
        if not isinstance(self.latency_prob, (int, float)) or not 0.0 <= self.latency_prob <= 1.0:
            raise ValueError(f"randomization.latency_prob must lie in [0, 1], got {self.latency_prob!r}")
