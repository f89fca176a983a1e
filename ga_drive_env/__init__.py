"""ga-drive environment: the urban lap of Arrigoni et al. as a Gymnasium env.

Importing this package registers ``GaDrive/UrbanLap-v0`` (single and batched entry points)
and, unless ``NUMBA_THREADING_LAYER`` is set, selects numba's ``workqueue`` threading layer:
the default OpenMP layer busy-waits, and on a machine whose cores are shared with other jobs
its parallel kernels slow down by 10x or more (docs/tuning.md); workqueue threads sleep.
Unless ``NUMBA_CACHE_DIR`` is set, it also points numba's on-disk cache at a folder keyed by
the package sources (:mod:`ga_drive_env.numba_cache`: numba alone would load stale kernels).
"""

from __future__ import annotations

import os

import numba
from gymnasium.envs.registration import register, registry

from ga_drive_env.numba_cache import default_cache_dir

if "NUMBA_THREADING_LAYER" not in os.environ:
    numba.config.THREADING_LAYER = "workqueue"
if "NUMBA_CACHE_DIR" not in os.environ:  # before any kernel is defined (it looks up its cache)
    numba.config.CACHE_DIR = str(default_cache_dir())

from ga_drive_env._version import __version__
from ga_drive_env.config import EnvConfig
from ga_drive_env.obstacles import EllipseObstacle
from ga_drive_env.scenarios import SCENARIO_NAMES, ScenarioSpec, get_scenario
from ga_drive_env.tracks.track import Track, load_track
from ga_drive_env.vehicle import VehicleParams, default_vehicle

ENV_ID = "GaDrive/UrbanLap-v0"

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="ga_drive_env.env:UrbanLapEnv",
             vector_entry_point="ga_drive_env.vector:UrbanLapVectorEnv")

__all__ = [
    "ENV_ID",
    "SCENARIO_NAMES",
    "EllipseObstacle",
    "EnvConfig",
    "ScenarioSpec",
    "Track",
    "VehicleParams",
    "__version__",
    "default_vehicle",
    "get_scenario",
    "load_track",
]
