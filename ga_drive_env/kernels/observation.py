"""The flat RL observation as a kernel (layout and scales documented in observation.py)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ga_drive_env.kernels.chs import heading_curvature, wrap_ds
from ga_drive_env.kernels.obstacles import IO_S, IO_THETA, IO_VS, IO_VY, IO_Y
from ga_drive_env.state import IX_DELTA, IX_OMEGA, IX_PSI, IX_S, IX_TAU, IX_VX, IX_VY, IX_Y

OBS_LIMIT = 10.0
"""Every entry is clipped to +-OBS_LIMIT [-]."""
N_STATE_FEATURES = 10
"""Entries before the curvature preview [-]."""
N_OBSTACLE_FEATURES = 7
"""Entries of one obstacle block [-]."""


@njit(cache=True)
def build_observation(x, v_ref, obstacles, track, p, half_width, preview_spacing,
                      n_preview, n_obstacles, obstacle_range, out):
    """Fill ``out`` (observation_size,) float32 from the state and the obstacles.

    Args:
        x: (NX,) plant state.
        v_ref: reference speed [m/s].
        obstacles: (K, 7) obstacles ``[s, y, theta, V_s, V_y, a, b]``.
        track: track table.
        p: vehicle kernel parameters (for the actuator scales).
        half_width: half the nominal road width, the lateral scale [m] (a fixed scale, also
            where the road's width varies along s).
        preview_spacing: curvature preview step [m].
        n_preview: number of preview points.
        n_obstacles: obstacle blocks.
        obstacle_range: obstacles farther than this along the road are left out [m].
        out: written with the observation.
    """
    theta_c, _ = heading_curvature(track, x[IX_S])
    e_psi = x[IX_PSI] - theta_c
    tau_scale = p.tau_max if x[IX_TAU] >= 0.0 else -p.tau_min
    feats = (x[IX_Y] / half_width, math.sin(e_psi), math.cos(e_psi),
             (x[IX_VX] - v_ref) / 10.0, x[IX_VX] / 20.0, x[IX_VY] / 5.0, x[IX_OMEGA] / 2.0,
             x[IX_DELTA] / p.delta_max, x[IX_TAU] / tau_scale, v_ref / 20.0)
    for i in range(N_STATE_FEATURES):
        out[i] = feats[i]
    for i in range(n_preview):
        _, kappa = heading_curvature(track, x[IX_S] + (i + 1) * preview_spacing)
        out[N_STATE_FEATURES + i] = 5.0 * kappa
    base = N_STATE_FEATURES + n_preview
    out[base:] = 0.0
    k = obstacles.shape[0]
    ds = np.empty(k)
    for j in range(k):
        ds[j] = wrap_ds(obstacles[j, IO_S] - x[IX_S], track.length)
    order = np.argsort(np.abs(ds))
    filled = 0
    for j in order:
        if filled == n_obstacles or abs(ds[j]) > obstacle_range:
            break
        o = base + filled * N_OBSTACLE_FEATURES
        out[o] = 1.0
        out[o + 1] = ds[j] / obstacle_range
        out[o + 2] = (obstacles[j, IO_Y] - x[IX_Y]) / half_width
        out[o + 3] = obstacles[j, IO_Y] / half_width
        out[o + 4] = obstacles[j, IO_VS] / 10.0
        out[o + 5] = obstacles[j, IO_VY] / 5.0
        out[o + 6] = obstacles[j, IO_THETA]
        filled += 1
    for i in range(out.shape[0]):
        out[i] = min(max(out[i], -OBS_LIMIT), OBS_LIMIT)
