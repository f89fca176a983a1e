"""Track look-ups used inside the model kernels.

| symbol    | meaning                                          | unit  | paper label |
|-----------|--------------------------------------------------|-------|-------------|
| s         | curvilinear abscissa (arc length)                | m     | eq:CHS_1    |
| theta_c   | centreline heading, unwrapped along the lap      | rad   | eq:CHS_2    |
| kappa     | centreline curvature theta'_cs                   | 1/m   | eq:CHS_2    |

The exact Cubic Hermite Spline lives in :mod:`ga_drive_env.track`; the kernels read a dense,
uniformly spaced table of ``theta_c`` and ``kappa`` sampled from it (linear interpolation
costs one multiply-add, where the spline would cost an ``atan2`` and a segment search).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit


class TrackTable(NamedTuple):
    """Uniform table of the centreline over one lap, for kernels.

    Attributes:
        length: lap length L [m].
        ds: table spacing, ``length / (n - 1)`` [m].
        theta: (n,) heading theta_c at ``i * ds``, unwrapped, ``theta[-1] = theta[0] + 2 pi``
            for a counter-clockwise lap [rad].
        kappa: (n,) curvature at ``i * ds``, ``kappa[-1] = kappa[0]`` [1/m].
    """

    length: float
    ds: float
    theta: np.ndarray
    kappa: np.ndarray


@njit(cache=True)
def wrap_s(s, length):
    """Map an abscissa onto [0, length) [m]; the one place where ``s`` is wrapped."""
    r = s % length
    if r >= length:  # s slightly below a multiple of length rounds up to length
        r = 0.0
    return r


@njit(cache=True)
def heading_curvature(track, s):
    """Centreline heading theta_c [rad] and curvature [1/m] at abscissa ``s`` [m] (any lap).

    The heading carries the whole laps' ``2 pi`` offsets of the table only within one lap;
    callers use it through sin/cos or wrapped differences.
    """
    u = wrap_s(s, track.length) / track.ds
    i = int(u)
    last = track.theta.shape[0] - 2
    if i > last:
        i = last
    f = u - i
    theta = track.theta[i] + f * (track.theta[i + 1] - track.theta[i])
    kappa = track.kappa[i] + f * (track.kappa[i + 1] - track.kappa[i])
    return theta, kappa
