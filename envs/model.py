"""MJCF of the four-wheel skid-steer robot, generated from `RobotParams`."""

from __future__ import annotations

import mujoco

from .params import RobotParams

WHEEL_NAMES = ("fl", "rl", "fr", "rr")
"""Wheel order of every torque vector: front-left, rear-left, front-right, rear-right."""

_CHASSIS_HEIGHT = 0.15
"""Chassis box height in m; only its look and the CG height depend on it."""


def wheel_positions(p: RobotParams) -> dict[str, tuple[float, float]]:
    """Wheel centre (x, y) relative to the CG for each wheel name."""
    y = p.track_width / 2
    return {"fl": (p.front_axle, y), "rl": (-p.rear_axle, y),
            "fr": (p.front_axle, -y), "rr": (-p.rear_axle, -y)}


def mjcf(p: RobotParams) -> str:
    """The robot and a flat floor as an MJCF string; only wheel-floor pairs can collide."""
    chassis_mass = p.mass - 4 * p.wheel_mass
    izz = p.chassis_yaw_inertia
    # Roll/pitch inertia are not in the SPEC; a solid box of the chassis footprint is plausible.
    length = p.front_axle + p.rear_axle + 2 * p.wheel_radius
    ixx = chassis_mass * (p.track_width**2 + _CHASSIS_HEIGHT**2) / 12
    iyy = chassis_mass * (length**2 + _CHASSIS_HEIGHT**2) / 12
    if p.wheel_geom == "sphere":
        wheel_geom = f'type="sphere" size="{p.wheel_radius}"'
    else:
        wheel_geom = f'type="cylinder" size="{p.wheel_radius} 0.03" euler="90 0 0"'
    # Wheel bodies carry almost no inertia of their own: `wheel_inertia` is all armature.
    tiny = 1e-5
    wheels, motors = [], []
    for name, (x, y) in wheel_positions(p).items():
        wheels.append(f"""
      <body name="{name}" pos="{x} {y} 0">
        <inertial pos="0 0 0" mass="{p.wheel_mass}" diaginertia="{tiny} {tiny} {tiny}"/>
        <joint name="{name}" type="hinge" axis="0 1 0" armature="{p.wheel_inertia}"
               damping="{p.wheel_damping}"/>
        <geom name="{name}" {wheel_geom} contype="1" conaffinity="0" friction="{p.friction} 0.005 0.0001"/>
      </body>""")
        motors.append(f'<motor name="{name}" joint="{name}" gear="1"/>')
    return f"""
<mujoco model="skid_steer">
  <option timestep="{1.0 / p.physics_hz}" integrator="implicitfast" solver="Newton"
          cone="{p.friction_cone}" iterations="{p.solver_iterations}" ls_iterations="{p.ls_iterations}">
    <flag eulerdamp="disable"/>
  </option>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1" contype="0" conaffinity="1"
          friction="{p.friction} 0.005 0.0001"/>
    <body name="chassis" pos="0 0 {p.wheel_radius}">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="{chassis_mass}" diaginertia="{ixx} {iyy} {izz}"/>
      <geom name="chassis" type="box" size="{length / 2} {p.track_width / 2 - 0.04} {_CHASSIS_HEIGHT / 2}"
            contype="0" conaffinity="0" mass="0"/>{"".join(wheels)}
    </body>
  </worldbody>
  <actuator>
    {"".join(motors)}
  </actuator>
</mujoco>
"""


def mj_model(p: RobotParams) -> mujoco.MjModel:
    """Compiled MuJoCo model of `p`."""
    return mujoco.MjModel.from_xml_string(mjcf(p))
