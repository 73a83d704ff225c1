"""slam_env: a Gymnasium environment for landmark SLAM with a car-like robot.

``import slam_env`` registers ``slam_env/LandmarkSLAM-v0``::

    import gymnasium as gym
    import slam_env

    env = gym.make("slam_env/LandmarkSLAM-v0", scenario="paper41", noise="low")
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from slam_env.config import (
    NOISE_PRESETS,
    EnvConfig,
    NoiseConfig,
    SensorConfig,
    VehicleConfig,
    resolve_noise,
)
from slam_env.controller import Route, WaypointController
from slam_env.env import LandmarkSLAMEnv
from slam_env.geometry import wrap_angle
from slam_env.log import EpisodeLog, simulate
from slam_env.render import Overlay
from slam_env.scenario import BUILTIN_SCENARIOS, Scenario, load_scenario
from slam_env.sensor import BEARING, RANGE, visible_landmarks
from slam_env.vehicle import bicycle_step

__all__ = [
    "BEARING",
    "BUILTIN_SCENARIOS",
    "ENV_ID",
    "NOISE_PRESETS",
    "RANGE",
    "EnvConfig",
    "EpisodeLog",
    "LandmarkSLAMEnv",
    "NoiseConfig",
    "Overlay",
    "Route",
    "Scenario",
    "SensorConfig",
    "VehicleConfig",
    "WaypointController",
    "bicycle_step",
    "load_scenario",
    "resolve_noise",
    "simulate",
    "visible_landmarks",
    "wrap_angle",
]

ENV_ID = "slam_env/LandmarkSLAM-v0"

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="slam_env.env:LandmarkSLAMEnv")
