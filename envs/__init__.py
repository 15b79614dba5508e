"""The four-wheel skid-steer robot as an MJX environment (no learning code lives here)."""

from brax.envs import register_environment

from .bound import STEADY_SECONDS, Episode, episode_from_rest, full_torque_bound, full_torque_speeds
from .expert import expert_torques
from .params import Randomization, RobotParams, TaskParams
from .skid_steer import (
    ENV_NAME,
    INTEGRAL_FIELDS,
    OBS_FIELDS,
    SkidSteerEnv,
    action_to_torques,
    observation_fields,
    torques_to_action,
)

register_environment(ENV_NAME, SkidSteerEnv)

__all__ = [
    "ENV_NAME", "Episode", "INTEGRAL_FIELDS", "OBS_FIELDS", "STEADY_SECONDS", "Randomization", "RobotParams",
    "SkidSteerEnv", "TaskParams",
    "action_to_torques", "episode_from_rest", "expert_torques", "full_torque_bound", "full_torque_speeds",
    "observation_fields", "torques_to_action",
]
