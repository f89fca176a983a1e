"""Flat, normalised observation for RL (docs/design.md §5.4); planners read ``info`` instead.

Layout (float32, each entry divided by the scale shown, clipped to +-OBS_LIMIT):

| index            | quantity                                        | scale            |
|------------------|-------------------------------------------------|------------------|
| 0                | y, lateral offset                               | road_width / 2   |
| 1, 2             | sin, cos of heading error psi - theta_c          | 1                |
| 3                | V_x - v_ref                                     | 10 m/s           |
| 4                | V_x                                             | 20 m/s           |
| 5                | V_y                                             | 5 m/s            |
| 6                | omega                                           | 2 rad/s          |
| 7                | delta                                           | delta_max        |
| 8                | tau                                             | tau_max or |tau_min| |
| 9                | v_ref                                           | 20 m/s           |
| 10 .. 10+P-1     | curvature at s + i * preview_spacing, i = 1..P  | 1 / 5 m^-1       |
| then K blocks of | present, ds, y_o - y, y_o, V_s, V_y, theta      | see below        |

Obstacle block scales: 1, obstacle_range, half-width, half-width, 10 m/s, 5 m/s, 1 rad.

Obstacle blocks list the K nearest obstacles within ``obstacle_range`` of the ego (signed
along-road distance ds, nearest first); absent ones are all zeros.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from ga_drive_env.kernels.observation import (
    N_OBSTACLE_FEATURES,
    N_STATE_FEATURES,
    OBS_LIMIT,
    build_observation,
)

__all__ = ["OBS_LIMIT", "build_observation", "observation_size", "observation_space"]




def observation_size(n_preview: int, n_obstacles: int) -> int:
    """Length of the observation vector."""
    return N_STATE_FEATURES + n_preview + N_OBSTACLE_FEATURES * n_obstacles


def observation_space(n_preview: int, n_obstacles: int) -> spaces.Box:
    """The env's ``observation_space``."""
    n = observation_size(n_preview, n_obstacles)
    return spaces.Box(-OBS_LIMIT, OBS_LIMIT, (n,), dtype=np.float32)
