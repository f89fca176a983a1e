"""World-frame poses and accurate ego-obstacle clearances for the env (docs/design.md §4.2).

| symbol   | meaning                                         | unit |
|----------|-------------------------------------------------|------|
| X, Y     | world-frame position                            | m    |
| theta_c  | road heading at s                               | rad  |
| n        | left normal of the road, (-sin theta_c, cos theta_c) | - |

The planner measures gaps in the curvilinear plane (paper fig:OBS); the env measures them in
the world frame, where a turn does not distort the ellipses.
"""

from __future__ import annotations

import math

from numba import njit

from ga_drive_env.kernels.chs import heading_curvature, table_cell
from ga_drive_env.kernels.ellipse import ellipse_gap
from ga_drive_env.kernels.obstacles import IO_A, IO_B, IO_S, IO_THETA, IO_Y
from ga_drive_env.state import IX_PSI, IX_S, IX_Y


@njit(cache=True)
def world_point(xy, track, s, y):
    """World position (X, Y) [m] of the curvilinear point (s, y) [m], and theta_c(s) [rad].

    ``xy`` is the (n, 2) world centreline sampled like ``track`` (same n and spacing).
    """
    i, f = table_cell(track, s)
    theta_c, _ = heading_curvature(track, s)
    cx = xy[i, 0] + f * (xy[i + 1, 0] - xy[i, 0])
    cy = xy[i, 1] + f * (xy[i + 1, 1] - xy[i, 1])
    return cx - y * math.sin(theta_c), cy + y * math.cos(theta_c), theta_c


@njit(cache=True)
def ego_clearances(x, obstacles, xy, track, ego_a, ego_b, out):
    """Accurate gap [m] between the ego ellipse and each obstacle (negative: overlap).

    Args:
        x: (NX,) ego state.
        obstacles: (K, 7) obstacles ``[s, y, theta, V_s, V_y, a, b]``.
        xy: (n, 2) world centreline sampled like ``track``.
        track: track table.
        ego_a: ego semi-axis along its heading [m].
        ego_b: ego semi-axis across [m].
        out: (K,) written with the gaps.
    """
    ex, ey, _ = world_point(xy, track, x[IX_S], x[IX_Y])
    for j in range(obstacles.shape[0]):
        ox, oy, theta_c = world_point(xy, track, obstacles[j, IO_S], obstacles[j, IO_Y])
        out[j] = ellipse_gap(ex, ey, x[IX_PSI], ego_a, ego_b, ox, oy,
                             theta_c + obstacles[j, IO_THETA], obstacles[j, IO_A],
                             obstacles[j, IO_B])
