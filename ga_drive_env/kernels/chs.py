"""Cubic Hermite Spline (CHS) kernels: evaluation, projection, fitting, table look-ups.

| symbol    | meaning                                          | unit  | paper label |
|-----------|--------------------------------------------------|-------|-------------|
| s         | curvilinear abscissa (arc length)                | m     | eq:CHS_1    |
| t         | local parameter on a segment, (s - s_j) / h_j    | -     | eq:CHS_1    |
| h_j       | segment length s_{j+1} - s_j                     | m     | eq:CHS_1    |
| p_j       | knot position (X, Y)                             | m     | eq:CHS_1    |
| m_j       | knot tangent dp/ds; eq:CHS_1's d = h_j m_j       | -     | eq:CHS_1    |
| theta_c   | centreline heading, unwrapped along the lap      | rad   | eq:CHS_2    |
| kappa     | centreline curvature theta'_cs                   | 1/m   | eq:CHS_2    |
| u_k, p_k  | abscissa and position of a raw survey point      | m     | eq:res_1    |
| dw_l, dw_r| widening of the road left / right of the nominal  | m     | -           |

:class:`ga_drive_env.tracks.track.Track` owns the spline's arrays and calls these kernels. The
vehicle kernels read a dense, uniformly spaced table of ``theta_c`` and ``kappa`` sampled
from it (linear interpolation costs one multiply-add, where the spline would cost an
``atan2`` and a segment search).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit, vectorize

NO_WIDTH_OFFSET = np.zeros(1)
"""(1,) zero offset: the road edges and bounds of a road of constant width (read-only)."""
NO_WIDTH_OFFSET.setflags(write=False)


class TrackTable(NamedTuple):
    """Uniform table of the centreline over one lap, for kernels.

    The road's width along s is carried as offsets from the nominal road (docs/design.md
    §2.4): at ``s`` the left edge is at ``y = half_width + dw_left`` and the right edge at
    ``y = -(half_width + dw_right)``, and the planners' bounds are ``b_yh + dw_left`` and
    ``b_yl - dw_right``, where ``half_width``, ``b_yl`` and ``b_yh`` are the nominal scalars
    the kernels already take. Offsets rather than absolute widths, so that a table built with
    only the first four fields (tests, hand-made roads) keeps its callers' scalar bounds, and
    a constant road adds an exact ``0.0``: its bounds are bit for bit the scalars.

    Attributes:
        length: lap length L [m].
        ds: table spacing, ``length / (n - 1)`` [m].
        theta: (n,) heading theta_c at ``i * ds``, unwrapped, ``theta[-1] = theta[0] + 2 pi``
            for a counter-clockwise lap [rad].
        kappa: (n,) curvature at ``i * ds``, ``kappa[-1] = kappa[0]`` [1/m].
        dw_left: (n,) widening of the road on the left at ``i * ds``, or (1,) for a constant
            one (:data:`NO_WIDTH_OFFSET`) [m].
        dw_right: (n,) or (1,) widening of the road on the right [m].
    """

    length: float
    ds: float
    theta: np.ndarray
    kappa: np.ndarray
    dw_left: np.ndarray = NO_WIDTH_OFFSET
    dw_right: np.ndarray = NO_WIDTH_OFFSET


@njit(cache=True, inline="always")
def wrap_s(s, length):
    """Map an abscissa onto [0, length) [m]; the one place where ``s`` is wrapped."""
    # floor, not fmod (``s % length``): a fifth of the cost, and it vectorises
    r = s - length * math.floor(s / length)
    if r < 0.0:  # s / length rounded up to the next integer
        r += length
    if r >= length:  # s slightly below a multiple of length rounds up to length
        r = 0.0
    return r


@njit(cache=True)
def table_cell(track, s):
    """Cell ``i`` and fraction ``f`` in [0, 1] of abscissa ``s`` [m] (any lap) in the table.

    Any (n, ...) array sampled like ``track`` (at ``k * track.ds``, k = 0..n-1) is
    interpolated at ``s`` as ``a[i] + f * (a[i + 1] - a[i])``.
    """
    u = wrap_s(s, track.length) / track.ds
    i = min(int(u), track.theta.shape[0] - 2)
    return i, u - i


@njit(cache=True)
def wrap_ds(ds, length):
    """Abscissa difference ``ds`` [m] mapped onto (-length/2, length/2] via ``wrap_s``."""
    half = 0.5 * length
    return half - wrap_s(half - ds, length)


@vectorize(["float64(float64)"], cache=True)
def wrap_angle(a):
    """Angle ``a`` [rad] mapped onto (-pi, pi]; the one angle wrap (scalars and arrays)."""
    return wrap_ds(a, 2.0 * math.pi)


@njit(cache=True)
def heading_curvature(track, s):
    """Centreline heading theta_c [rad] and curvature [1/m] at abscissa ``s`` [m] (any lap).

    The heading carries the whole laps' ``2 pi`` offsets of the table only within one lap;
    callers use it through sin/cos or wrapped differences.
    """
    i, f = table_cell(track, s)
    theta = track.theta[i] + f * (track.theta[i + 1] - track.theta[i])
    kappa = track.kappa[i] + f * (track.kappa[i + 1] - track.kappa[i])
    return theta, kappa


@njit(cache=True, inline="always")
def table_value(a, i, f):
    """``a[i] + f * (a[i + 1] - a[i])`` for a table array ``a`` (n,), or ``a[0]`` if (1,).

    For a (1,) array the index ``min(i, -1) = -1`` wraps to 0: the constant comes back
    exactly, without a branch.
    """
    j = min(i, a.shape[0] - 2)
    return a[j] + f * (a[j + 1] - a[j])


@njit(cache=True)
def width_offsets(track, s):
    """Widening of the road on the left and on the right at abscissa ``s`` [m] (any lap).

    Zero for a road of constant width (see :class:`TrackTable`).
    """
    i, f = table_cell(track, s)
    return table_value(track.dw_left, i, f), table_value(track.dw_right, i, f)


# --- exact spline --------------------------------------------------------------------------
# A closed CHS is three arrays: s_knots (K+1,) [m] with s_knots[0] = 0 and s_knots[K] = L,
# points (K+1, 2) [m] and tangents (K+1, 2) dp/ds [-] (per metre), last rows equal to the
# first. On segment j, h = s_{j+1} - s_j, t = (s - s_j) / h and the eq:CHS_1 tangents are
# d_0 = h * tangents[j], d_1 = h * tangents[j + 1]; storing dp/ds makes p C1 in s at knots.


@njit(cache=True)
def locate_segment(s_knots, s):
    """Index j with ``s_knots[j] <= s < s_knots[j + 1]`` for a wrapped ``s`` in [0, L) [m]."""
    lo = 0
    hi = s_knots.shape[0] - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if s_knots[mid] <= s:
            lo = mid
        else:
            hi = mid
    return lo


@njit(cache=True)
def segment_parameter(s_knots, length, s):
    """Segment ``j`` and local parameter ``t`` in [0, 1) of abscissa ``s`` [m] (any lap).

    ``length`` is ``s_knots[-1]`` [m], read once by the caller, outside its loop: reading it
    here made evaluate_chs 40 % slower (measured, numba 0.68.1).
    """
    sw = wrap_s(s, length)
    j = locate_segment(s_knots, sw)
    return j, (sw - s_knots[j]) / (s_knots[j + 1] - s_knots[j])


@njit(cache=True)
def segment_point(s_knots, points, tangents, j, t):
    """Point of segment ``j`` at local ``t`` in [0, 1] and its s-derivatives (eq:CHS_1).

    Returns:
        ``(x, y, x_s, y_s, x_ss, y_ss)``: position [m], first [-] and second [1/m]
        derivatives with respect to the abscissa s.
    """
    h = s_knots[j + 1] - s_knots[j]
    t2 = t * t
    t3 = t2 * t
    h00 = 2.0 * t3 - 3.0 * t2 + 1.0
    h10 = t3 - 2.0 * t2 + t
    h01 = -2.0 * t3 + 3.0 * t2
    h11 = t3 - t2
    d00 = 6.0 * t2 - 6.0 * t  # dH/dt
    d10 = 3.0 * t2 - 4.0 * t + 1.0
    d01 = -d00
    d11 = 3.0 * t2 - 2.0 * t
    e00 = 12.0 * t - 6.0  # d2H/dt2
    e10 = 6.0 * t - 4.0
    e01 = -e00
    e11 = 6.0 * t - 2.0
    p0x = points[j, 0]
    p0y = points[j, 1]
    p1x = points[j + 1, 0]
    p1y = points[j + 1, 1]
    m0x = h * tangents[j, 0]
    m0y = h * tangents[j, 1]
    m1x = h * tangents[j + 1, 0]
    m1y = h * tangents[j + 1, 1]
    x = h00 * p0x + h10 * m0x + h01 * p1x + h11 * m1x
    y = h00 * p0y + h10 * m0y + h01 * p1y + h11 * m1y
    xs = (d00 * p0x + d10 * m0x + d01 * p1x + d11 * m1x) / h
    ys = (d00 * p0y + d10 * m0y + d01 * p1y + d11 * m1y) / h
    xss = (e00 * p0x + e10 * m0x + e01 * p1x + e11 * m1x) / (h * h)
    yss = (e00 * p0y + e10 * m0y + e01 * p1y + e11 * m1y) / (h * h)
    return x, y, xs, ys, xss, yss


@njit(cache=True)
def evaluate_chs(s_knots, points, tangents, s, out):
    """Position and s-derivatives of the closed CHS at abscissae ``s`` (any lap).

    Args:
        s_knots: (K+1,) knot abscissae [m].
        points: (K+1, 2) knot positions [m].
        tangents: (K+1, 2) knot tangents dp/ds [-].
        s: (n,) abscissae [m], wrapped with :func:`wrap_s`.
        out: (n, 6) written with ``x, y`` [m], ``x_s, y_s`` [-], ``x_ss, y_ss`` [1/m].
    """
    length = s_knots[s_knots.shape[0] - 1]
    for i in range(s.shape[0]):
        j, t = segment_parameter(s_knots, length, s[i])
        x, y, xs, ys, xss, yss = segment_point(s_knots, points, tangents, j, t)
        out[i, 0] = x
        out[i, 1] = y
        out[i, 2] = xs
        out[i, 3] = ys
        out[i, 4] = xss
        out[i, 5] = yss


@njit(cache=True)
def _newton_on_segment(s_knots, points, tangents, j, t, qx, qy):
    """Local minimum of |p(t) - q| over t in [0, 1] on segment j, from ``t``; returns t, g.

    ``g`` is d(|p - q|^2 / 2)/dt at the result: at t = 0 a positive g (or at t = 1 a
    negative one) means the minimum lies on the neighbouring segment.
    """
    h = s_knots[j + 1] - s_knots[j]
    g = 0.0
    for _ in range(40):
        x, y, xs, ys, xss, yss = segment_point(s_knots, points, tangents, j, t)
        dx = x - qx
        dy = y - qy
        g = (dx * xs + dy * ys) * h  # d/dt of |p - q|^2 / 2
        gg = (xs * xs + ys * ys + dx * xss + dy * yss) * h * h
        if gg <= 1e-12:
            gg = (xs * xs + ys * ys) * h * h
        t_new = min(max(t - g / gg, 0.0), 1.0)
        if abs(t_new - t) < 1e-13:
            t = t_new
            break
        t = t_new
    return t, g


@njit(cache=True)
def project_to_frenet(s_knots, points, tangents, xy, out):
    """Curvilinear coordinates (s, y) of world points: the closest point of the centreline.

    A coarse search picks the knot chord nearest to each point; Newton on
    |p(t) - q|^2 then runs on that segment, moving to a neighbour while the minimum sits at
    a segment end. Unique for points closer to the centreline than its smallest radius of
    curvature (|y| < 5.3 m on the urban lap).

    Args:
        s_knots: (K+1,) knot abscissae [m].
        points: (K+1, 2) knot positions [m].
        tangents: (K+1, 2) knot tangents dp/ds [-].
        xy: (n, 2) world points [m].
        out: (n, 2) written with ``s`` in [0, L) [m] and the signed lateral offset y [m],
            positive to the left of the direction of travel.
    """
    n_seg = s_knots.shape[0] - 1
    length = s_knots[n_seg]
    for i in range(xy.shape[0]):
        qx = xy[i, 0]
        qy = xy[i, 1]
        best = 0
        best_d2 = np.inf
        best_t = 0.0
        for j in range(n_seg):  # coarse: distance to the chord p_j -> p_{j+1}
            ax = points[j, 0]
            ay = points[j, 1]
            cx = points[j + 1, 0] - ax
            cy = points[j + 1, 1] - ay
            c2 = cx * cx + cy * cy
            u = ((qx - ax) * cx + (qy - ay) * cy) / c2 if c2 > 0.0 else 0.0
            u = min(max(u, 0.0), 1.0)
            ex = ax + u * cx - qx
            ey = ay + u * cy - qy
            d2 = ex * ex + ey * ey
            if d2 < best_d2:
                best_d2 = d2
                best = j
                best_t = u
        j = best
        t, g = _newton_on_segment(s_knots, points, tangents, j, best_t, qx, qy)
        previous = -1
        for _ in range(n_seg):  # hop to a neighbour while the minimum is at an end
            if t <= 0.0 and g > 0.0:
                nxt = (j - 1) % n_seg
                t0 = 1.0
            elif t >= 1.0 and g < 0.0:
                nxt = (j + 1) % n_seg
                t0 = 0.0
            else:
                break
            if nxt == previous:  # the minimum is the knot itself
                break
            previous = j
            j = nxt
            t, g = _newton_on_segment(s_knots, points, tangents, j, t0, qx, qy)
        x, y, xs, ys, _, _ = segment_point(s_knots, points, tangents, j, t)
        speed = math.sqrt(xs * xs + ys * ys)
        out[i, 0] = wrap_s(s_knots[j] + t * (s_knots[j + 1] - s_knots[j]), length)
        out[i, 1] = (xs * (qy - y) - ys * (qx - x)) / speed


@njit(cache=True)
def partial_arc_lengths(s_knots, points, tangents, segments, t_ends, nodes, weights, out):
    """True arc length from the start of segment ``segments[i]`` to its ``t_ends[i]`` [m].

    Gauss-Legendre quadrature of |dp/ds| over ``[s_j, s_j + t h]``.

    Args:
        s_knots: (K+1,) knot abscissae [m].
        points: (K+1, 2) knot positions [m].
        tangents: (K+1, 2) knot tangents dp/ds [-].
        segments: (n,) int64 segment indices.
        t_ends: (n,) local parameters in [0, 1].
        nodes: (q,) Gauss-Legendre nodes on [-1, 1].
        weights: (q,) their weights.
        out: (n,) written with the arc lengths [m].
    """
    for i in range(segments.shape[0]):
        j = segments[i]
        half = 0.5 * t_ends[i]
        h = s_knots[j + 1] - s_knots[j]
        acc = 0.0
        for k in range(nodes.shape[0]):
            t = half * (nodes[k] + 1.0)
            _, _, xs, ys, _, _ = segment_point(s_knots, points, tangents, j, t)
            acc += weights[k] * math.sqrt(xs * xs + ys * ys)
        out[i] = acc * half * h


@njit(cache=True)
def tangent_normal_equations(s_knots, points, u, xy, diag, off, rhs):
    """Normal equations of the eq:res_1 least-squares fit of the knot tangents.

    With knot positions fixed, f_CHS(u_k) is linear in the tangents m (dp/ds): on segment j
    at t, ``f = H00 p_j + H01 p_{j+1} + h (H10 m_j + H11 m_{j+1})``. Each raw point p_k at
    abscissa u_k adds ``a a^T`` to the normal matrix and ``a (p_k - H00 p_j - H01 p_{j+1})``
    to ``rhs``, where ``a`` has ``h H10(t)`` at j and ``h H11(t)`` at ``j + 1`` (mod K): the
    matrix is symmetric and cyclic tridiagonal.

    Args:
        s_knots: (K+1,) knot abscissae [m], K >= 3.
        points: (K+1, 2) knot positions [m].
        u: (N,) abscissae of the raw points [m] (wrapped here).
        xy: (N, 2) raw points [m].
        diag: (K,) diagonal, accumulated into (zero it first) [m^2].
        off: (K,) ``off[j]`` couples j and ``(j + 1) % K``, accumulated into [m^2].
        rhs: (K, 2) accumulated into [m^2].
    """
    n_seg = s_knots.shape[0] - 1
    length = s_knots[n_seg]
    for k in range(u.shape[0]):
        j, t = segment_parameter(s_knots, length, u[k])
        h = s_knots[j + 1] - s_knots[j]
        t2 = t * t
        t3 = t2 * t
        a0 = h * (t3 - 2.0 * t2 + t)
        a1 = h * (t3 - t2)
        b0 = 2.0 * t3 - 3.0 * t2 + 1.0
        b1 = -2.0 * t3 + 3.0 * t2
        j1 = (j + 1) % n_seg
        diag[j] += a0 * a0
        diag[j1] += a1 * a1
        off[j] += a0 * a1
        for c in range(2):
            r = xy[k, c] - b0 * points[j, c] - b1 * points[j + 1, c]
            rhs[j, c] += a0 * r
            rhs[j1, c] += a1 * r


@njit(cache=True)
def _thomas(diag, off, rhs, out):
    """Solve the (non-cyclic) symmetric tridiagonal system with ``off[:-1]``, in place."""
    n = diag.shape[0]
    c = np.empty(n)
    beta = diag[0]
    c[0] = 0.0
    out[0] = rhs[0] / beta
    for i in range(1, n):
        c[i] = off[i - 1] / beta
        beta = diag[i] - off[i - 1] * c[i]
        out[i] = (rhs[i] - off[i - 1] * out[i - 1]) / beta
    for i in range(n - 2, -1, -1):
        out[i] -= c[i + 1] * out[i + 1]


@njit(cache=True)
def solve_cyclic_tridiagonal(diag, off, rhs, out):
    """Solve ``A x = rhs`` for a symmetric positive definite cyclic tridiagonal A.

    Sherman-Morrison on the corner element and two Thomas sweeps, O(K), no LAPACK.

    Args:
        diag: (K,) diagonal of A, K >= 3.
        off: (K,) ``off[j] = A[j, (j + 1) % K]``.
        rhs: (K, m) right-hand sides.
        out: (K, m) written with the solutions.
    """
    n = diag.shape[0]
    gamma = -diag[0]
    corner = off[n - 1]
    d = diag.copy()
    d[0] -= gamma
    d[n - 1] -= corner * corner / gamma
    u = np.zeros(n)
    u[0] = gamma
    u[n - 1] = corner
    z = np.empty(n)
    _thomas(d, off, u, z)
    y = np.empty(n)
    for col in range(rhs.shape[1]):
        _thomas(d, off, rhs[:, col].copy(), y)
        factor = (y[0] + corner * y[n - 1] / gamma) / (1.0 + z[0] + corner * z[n - 1] / gamma)
        for i in range(n):
            out[i, col] = y[i] - factor * z[i]


# --- fitting helpers -----------------------------------------------------------------------


@njit(cache=True)
def nearest_in_window(curve, xy, centre, half, best, d2):
    """Nearest sample of a closed polyline to each point, searched near a given sample.

    Used by the fit to re-parametrise survey points on a smoothed curve: point ``k`` is only
    compared with samples ``centre[k] - half .. centre[k] + half`` (mod m), so that it cannot
    jump to another part of the road that passes close by.

    Args:
        curve: (m, 2) samples of a closed curve, the first not repeated at the end [m].
        xy: (n, 2) points [m].
        centre: (n,) int64 sample index to search around.
        half: samples searched on either side.
        best: (n,) int64 written with the nearest sample's index in [0, m).
        d2: (n,) written with the squared distance to it [m^2].
    """
    m = curve.shape[0]
    for k in range(xy.shape[0]):
        qx = xy[k, 0]
        qy = xy[k, 1]
        b = 0
        bd = np.inf
        for off in range(-half, half + 1):
            j = (centre[k] + off) % m
            dx = curve[j, 0] - qx
            dy = curve[j, 1] - qy
            d = dx * dx + dy * dy
            if d < bd:
                bd = d
                b = j
        best[k] = b
        d2[k] = bd


@njit(cache=True)
def spline_heading_curvature(derivatives, theta, kappa):
    """Heading theta_c = atan2(Y'_s, X'_s) [rad] and curvature theta'_cs [1/m] (eq:CHS_2).

    Args:
        derivatives: (n, 6) rows of :func:`evaluate_chs` (X, Y and their first and second
            s-derivatives).
        theta: (n,) out: heading in (-pi, pi] [rad].
        kappa: (n,) out: curvature, positive turning left [1/m].

    libm's ``atan2`` and a cube of ``sqrt`` rather than numpy's ``arctan2``, ``hypot`` and
    ``**``, whose AVX-512 code differs from libm in the last bits (docs/reproducibility.md).
    """
    for i in range(derivatives.shape[0]):
        dx, dy = derivatives[i, 2], derivatives[i, 3]
        theta[i] = math.atan2(dy, dx)
        speed = math.sqrt(dx * dx + dy * dy)
        kappa[i] = (dx * derivatives[i, 5] - dy * derivatives[i, 4]) / (speed * speed * speed)
