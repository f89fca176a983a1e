"""Obstacle rows as kernels see them, and their constant-speed motion (paper sec:GA_Constr).

Kernels see obstacles as a ``(K, NO)`` float64 array whose columns are the ``IO_*``
constants below, the layout of ``StepInfo["obstacles"]``.
"""

from __future__ import annotations

from numba import njit

from ga_drive_env.kernels.chs import wrap_s

IO_S, IO_Y, IO_THETA, IO_VS, IO_VY, IO_A, IO_B = range(7)
"""Columns of an obstacle row: ``[s, y, theta, v_s, v_y, a, b]`` [m, m, rad, m/s, m/s, m, m]."""
NO = 7
"""Number of columns of an obstacle row."""


@njit(cache=True)
def propagate(obstacles, t, length, out):
    """Constant-speed motion of obstacles over ``t`` in the curvilinear frame.

    ``s(t) = wrap_s(s + v_s t, L)``, ``y(t) = y + v_y t``; heading, speeds and semi-axes are
    copied. ``out`` may alias ``obstacles``.

    Args:
        obstacles: (K, NO) rows ``[s, y, theta, v_s, v_y, a, b]``.
        t: time ahead [s] (negative goes back).
        length: lap length L [m].
        out: (K, NO) written with the moved rows.
    """
    for i in range(obstacles.shape[0]):
        s = obstacles[i, IO_S] + obstacles[i, IO_VS] * t
        y = obstacles[i, IO_Y] + obstacles[i, IO_VY] * t
        for j in range(NO):
            out[i, j] = obstacles[i, j]
        out[i, IO_S] = wrap_s(s, length)
        out[i, IO_Y] = y
