"""ga-drive environment: the urban lap of Arrigoni et al. as a Gymnasium env.

Importing this package registers ``GaDrive/UrbanLap-v0``; it has no other side effects.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from ga_drive_env.config import EnvConfig
from ga_drive_env.obstacles import EllipseObstacle
from ga_drive_env.scenarios import SCENARIO_NAMES, ScenarioSpec, get_scenario
from ga_drive_env.tracks.track import Track, load_track
from ga_drive_env.vehicle import VehicleParams, default_vehicle

ENV_ID = "GaDrive/UrbanLap-v0"

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="ga_drive_env.env:UrbanLapEnv")

__all__ = [
    "ENV_ID",
    "SCENARIO_NAMES",
    "EllipseObstacle",
    "EnvConfig",
    "ScenarioSpec",
    "Track",
    "VehicleParams",
    "default_vehicle",
    "get_scenario",
    "load_track",
]
