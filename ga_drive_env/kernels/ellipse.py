"""Ellipse-ellipse gaps: accurate (env, clearances and collisions) and five-line (planner).

| symbol        | meaning                                                   | unit | paper label  |
|---------------|-----------------------------------------------------------|------|--------------|
| c_i = (cx, cy)| centre of ellipse i (1: ego, 2: obstacle)                 | m    | fig:OBS      |
| th_i          | heading of the ``a`` semi-axis of ellipse i               | rad  | fig:OBS      |
| a_i, b_i      | semi-axes along and across th_i                           | m    | sec:GA_Constr|
| d, phi_d      | length and direction of the centre line c_2 - c_1         | m,rad| fig:OBS2     |
| n(phi)        | unit direction (cos phi, sin phi)                         | -    |              |
| h_i(n)        | support function of the centred ellipse i,                | m    |              |
|               | sqrt(a_i^2 (n.u_i)^2 + b_i^2 (n.v_i)^2)                   |      |              |
| g(phi)        | separation of the two ellipses along n: n.(c_2 - c_1)     | m    |              |
|               | - h_1(n) - h_2(n)                                         |      |              |
| e, n_perp     | unit vector along the centre line and its left normal     | -    | fig:OBS2     |
| w             | ego half-width across the centre line, h_1(n_perp)        | m    | fig:OBS2     |
| dist_rel      | approximate gap, shortest of the five line gaps           | m    | eq:GA_const1 |

The geometry is planar and frame-agnostic: callers pass world coordinates or curvilinear
``(s, y)`` as they see fit (the planner works in the curvilinear frame, as the paper does;
a caller working in ``(s, y)`` must unwrap ``s`` differences across the lap start itself).

**Accurate gap** (:func:`ellipse_gap`). For two compact convex sets, the distance between
them equals the widest empty slab between them (separating-hyperplane duality):

    gap = max_phi g(phi),   g(phi) = n.(c_2 - c_1) - h_1(n) - h_2(n),

where ``h_1 + h_2`` is the support function of the Minkowski sum of the two centred
ellipses. When the ellipses are disjoint the maximum is the minimum distance between the
boundaries; when they overlap (boundaries crossing, or one inside the other) every ``g`` is
negative and the maximum is minus the *penetration depth*: the length of the shortest
translation that separates them. ``g`` is closed form (two square roots), so the search is a
1-D maximisation: a scan of ``N_SCAN`` directions starting at the centre line, then a
safeguarded Newton iteration on ``g'`` inside the bracket of every sampled local maximum.
Every value it returns is ``g`` of a real direction, so it never overstates the gap. For
disjoint ellipses the directions with ``g > 0`` form one arc on which ``g`` has a single
stationary point (there ``g'' = -g - rho < 0``, rho the radius of curvature of the
Minkowski sum), so the search cannot settle on a wrong positive maximum. Measured against
dense boundary sampling, the error is below 1e-6 m for aspect ratios ``a/b`` up to 8 and
gaps down to 1e-5 m, and within the sampling's resolution up to ``a/b = 50``, even with a
4-direction scan. The 32-direction scan is for overlaps, where ``g`` may have several
negative maxima: on 5000 random overlaps (``a/b <= 8``) it matches a 512-direction scan to
1e-14 m. It is symmetric in the two ellipses (swapping them
maps ``phi`` to ``phi + pi`` and the scan grid onto itself) and exact for circles
(``g(0) = |c_2 - c_1| - r_1 - r_2``, sampled at the first scan direction).

**Approximate gap** (:func:`ellipse_gap_approx`, paper sec:GA_Constr, fig:OBS2). Five lines
parallel to the centre line, at perpendicular offsets ``k w / 3``, ``k = -2..2``, where ``w``
is the ego's half-width seen across the centre line, ``w = h_1(n_perp)``. That is the
paper's "1/3 and 2/3 of the semi-minor axis, or semi-major depending on the relative
position": ``w = b_1`` when the obstacle is straight ahead or behind the ego, ``w = a_1``
when it is beside, and it varies smoothly in between. Each line is intersected with both
ellipses in closed form (one quadratic each); the gap on a line is the distance between the
facing intersection points, or minus the overlap of the two chords when they overlap. Lines
that miss the obstacle are skipped (the centre line never misses). The result is the
shortest line gap. A positive line gap is the distance between two boundary points, so a
positive result never understates the true gap; it is exact when the closest points lie on
one of the lines (aligned head-on: ``d - a_1 - a_2``; side by side: ``d - b_1 - b_2``).
A negative result is a chord overlap, so the ellipses do overlap, but it is not a
penetration depth; a shallow overlap between the lines can be missed. It is not symmetric:
the lines are placed from the ego (the first ellipse). On driving poses (ego 2.0 x 0.95 m,
obstacle 2 x 1 m, headings within +-30 deg, centres 0.5-15 m apart) it over-estimates the
gap by 0.18 m on average and 0.57 m at most, by 0.055 m on average and 0.19 m at most where
the gap is under 1 m; under 1 % of overlaps are missed, by at most a few cm
(``tests/unit/test_ellipse.py`` measures and bounds this).
"""

from __future__ import annotations

import math

from numba import njit

from ga_drive_env.kernels.obstacles import IO_A, IO_B, IO_S, IO_THETA, IO_Y

N_SCAN = 32
"""Directions sampled over the full circle before refinement in :func:`ellipse_gap` [-]."""
N_REFINE = 30
"""Most safeguarded Newton iterations per sampled local maximum [-]."""
PSI_TOL = 1e-8
"""Refinement stops when the bracket or the Newton step is this small [rad]."""


@njit(cache=True)
def _separation(c, s, d, p1, q1, k1, m1, p2, q2, k2, m2):
    """Separation g at (cos psi, sin psi) = (c, s), psi measured from the centre line [m].

    ``h_i^2 = p_i + q_i cos(2 psi - 2 alpha_i)`` with ``p = (a^2 + b^2)/2``,
    ``q = (a^2 - b^2)/2``, ``(k_i, m_i) = (cos 2 alpha_i, sin 2 alpha_i)`` and
    ``alpha_i`` the ellipse heading relative to the centre line.
    """
    c2 = c * c - s * s
    s2 = 2.0 * c * s
    w1 = p1 + q1 * (c2 * k1 + s2 * m1)
    w2 = p2 + q2 * (c2 * k2 + s2 * m2)
    return d * c - math.sqrt(w1) - math.sqrt(w2)


@njit(cache=True)
def _support_derivatives(c2, s2, p, q, k, m):
    """h, h', h'' of one ellipse at (cos 2 psi, sin 2 psi) = (c2, s2) [m, m/rad, m/rad^2]."""
    w = p + q * (c2 * k + s2 * m)
    dw = -2.0 * q * (s2 * k - c2 * m)
    ddw = -4.0 * (w - p)
    h = math.sqrt(w)
    return h, dw / (2.0 * h), (2.0 * w * ddw - dw * dw) / (4.0 * h * w)


@njit(cache=True)
def _separation_derivatives(psi, d, p1, q1, k1, m1, p2, q2, k2, m2):
    """g(psi), g'(psi), g''(psi) of :func:`_separation` [m, m/rad, m/rad^2]."""
    c = math.cos(psi)
    s = math.sin(psi)
    c2 = c * c - s * s
    s2 = 2.0 * c * s
    h1, dh1, ddh1 = _support_derivatives(c2, s2, p1, q1, k1, m1)
    h2, dh2, ddh2 = _support_derivatives(c2, s2, p2, q2, k2, m2)
    return d * c - h1 - h2, -d * s - dh1 - dh2, -d * c - ddh1 - ddh2


@njit(cache=True)
def _refine(psi0, g0, half_bracket, d, p1, q1, k1, m1, p2, q2, k2, m2):
    """Largest g [m] found by safeguarded Newton on g' in psi0 +- half_bracket [rad].

    Starts from the scan's sample psi0 [rad], whose separation is g0 [m].
    """
    lo = psi0 - half_bracket
    hi = psi0 + half_bracket
    best = g0
    x = psi0
    for _ in range(N_REFINE):
        g, dg, ddg = _separation_derivatives(x, d, p1, q1, k1, m1, p2, q2, k2, m2)
        best = max(best, g)
        if dg > 0.0:
            lo = x
        else:
            hi = x
        if ddg < 0.0:
            step = -dg / ddg
            if abs(step) < PSI_TOL:
                break  # the next g differs by about |g''| step^2 / 2 < 1e-15 m
            x_new = x + step
            if not (lo < x_new < hi):
                x_new = 0.5 * (lo + hi)
        else:
            x_new = 0.5 * (lo + hi)
        if hi - lo < PSI_TOL:
            break
        x = x_new
    return best


@njit(cache=True)
def ellipse_gap(cx1, cy1, th1, a1, b1, cx2, cy2, th2, a2, b2):
    """Accurate signed gap between two ellipses [m] (see the module docstring).

    Args:
        cx1: centre x of ellipse 1 [m].
        cy1: centre y of ellipse 1 [m].
        th1: heading of the ``a1`` semi-axis [rad].
        a1: semi-axis along ``th1`` [m], > 0.
        b1: semi-axis across ``th1`` [m], > 0.
        cx2: centre x of ellipse 2 [m].
        cy2: centre y of ellipse 2 [m].
        th2: heading of the ``a2`` semi-axis [rad].
        a2: semi-axis along ``th2`` [m], > 0.
        b2: semi-axis across ``th2`` [m], > 0.

    Returns:
        Minimum distance between the boundaries when the ellipses are disjoint (error below
        1 cm; below 1e-6 m against dense sampling); zero when they touch; minus the
        penetration depth (the shortest translation that separates them) when they overlap
        [m].
    """
    dx = cx2 - cx1
    dy = cy2 - cy1
    d = math.hypot(dx, dy)
    phi_d = math.atan2(dy, dx)
    # h_i^2 = p_i + q_i cos(2 psi - 2 alpha_i), alpha_i = th_i - phi_d
    p1 = 0.5 * (a1 * a1 + b1 * b1)
    q1 = 0.5 * (a1 * a1 - b1 * b1)
    k1 = math.cos(2.0 * (th1 - phi_d))
    m1 = math.sin(2.0 * (th1 - phi_d))
    p2 = 0.5 * (a2 * a2 + b2 * b2)
    q2 = 0.5 * (a2 * a2 - b2 * b2)
    k2 = math.cos(2.0 * (th2 - phi_d))
    m2 = math.sin(2.0 * (th2 - phi_d))

    step = 2.0 * math.pi / N_SCAN
    c_step = math.cos(step)
    s_step = math.sin(step)
    # Stream the circular scan psi_k = k step, keeping g at k - 1, k and k + 1.
    g_first = _separation(1.0, 0.0, d, p1, q1, k1, m1, p2, q2, k2, m2)
    g_left = _separation(c_step, -s_step, d, p1, q1, k1, m1, p2, q2, k2, m2)
    g_mid = g_first
    c = 1.0
    s = 0.0
    best = g_first
    for k in range(N_SCAN):
        c_next = c * c_step - s * s_step
        s_next = s * c_step + c * s_step
        if k == N_SCAN - 1:
            g_right = g_first
        else:
            g_right = _separation(c_next, s_next, d, p1, q1, k1, m1, p2, q2, k2, m2)
        best = max(best, g_mid)
        if g_mid > g_left and g_mid >= g_right:
            psi = k * step
            g_ref = _refine(psi, g_mid, step, d, p1, q1, k1, m1, p2, q2, k2, m2)
            best = max(best, g_ref)
        g_left = g_mid
        g_mid = g_right
        c = c_next
        s = s_next
    return best


@njit(cache=True)
def _line_coefficients(ex, ey, th, a, b):
    """Coefficients of a line ``o n_perp + t e`` against a centred ellipse of heading ``th``.

    The line meets the ellipse where ``ae t^2 + 2 o be t + o^2 ge - 1 = 0`` with
    ``ae = (e.u)^2/a^2 + (e.v)^2/b^2`` [1/m^2] and ``be = (n.u)(e.u)/a^2 + (n.v)(e.v)/b^2``
    [1/m^2] (u, v the ellipse axes, n_perp = (-e_y, e_x)). Because e and n_perp are
    orthonormal, ``be^2 - ae ge = -1/(a b)^2``, so the reduced discriminant is
    ``ae - o^2/(a b)^2``.

    Returns:
        ``(ae, be)`` [1/m^2].
    """
    c = math.cos(th)
    s = math.sin(th)
    eu = ex * c + ey * s
    ev = -ex * s + ey * c
    # n_perp.u = -e.v and n_perp.v = e.u
    ia2 = 1.0 / (a * a)
    ib2 = 1.0 / (b * b)
    return eu * eu * ia2 + ev * ev * ib2, eu * ev * (ib2 - ia2)


@njit(cache=True)
def _facing_gap(t1_in, t1_out, t2_in, t2_out):
    """Gap between the chords [t1_in, t1_out] and [t2_in, t2_out] of one line [m].

    The distance between the facing ends when the chords are apart, else minus their overlap.
    """
    if t2_in >= t1_out:
        return t2_in - t1_out
    if t1_in >= t2_out:
        return t1_in - t2_out
    return max(t1_in, t2_in) - min(t1_out, t2_out)


@njit(cache=True)
def ellipse_gap_approx(cx1, cy1, th1, a1, b1, cx2, cy2, th2, a2, b2):
    """The paper's five-line approximate gap ``dist_rel`` from ego 1 to obstacle 2 [m].

    Lines parallel to the centre line at offsets ``k w / 3``, ``k = -2..2``, with ``w`` the
    ego's half-width across the centre line (``b1`` head-on, ``a1`` side by side); see the
    module docstring. Coincident centres use the ego heading as the centre line. Cost: two
    sin/cos pairs, one hypot and seven square roots (the discriminant is even in the offset,
    so lines ``+k`` and ``-k`` share theirs); no allocation.

    Args:
        cx1: ego centre x [m].
        cy1: ego centre y [m].
        th1: ego heading of the ``a1`` semi-axis [rad].
        a1: ego semi-axis along ``th1`` [m], > 0.
        b1: ego semi-axis across ``th1`` [m], > 0.
        cx2: obstacle centre x [m].
        cy2: obstacle centre y [m].
        th2: obstacle heading of the ``a2`` semi-axis [rad].
        a2: obstacle semi-axis along ``th2`` [m], > 0.
        b2: obstacle semi-axis across ``th2`` [m], > 0.

    Returns:
        Shortest gap between facing intersection points over the lines that hit both
        ellipses; minus the largest chord overlap when chords overlap [m]. Never below the
        true gap when positive.
    """
    dx = cx2 - cx1
    dy = cy2 - cy1
    d = math.hypot(dx, dy)
    if d > 0.0:
        ex = dx / d
        ey = dy / d
    else:
        ex = math.cos(th1)
        ey = math.sin(th1)
    ae1, be1 = _line_coefficients(ex, ey, th1, a1, b1)
    ae2, be2 = _line_coefficients(ex, ey, th2, a2, b2)
    inv_ae1 = 1.0 / ae1
    inv_ae2 = 1.0 / ae2
    iab1 = 1.0 / (a1 * b1 * a1 * b1)
    iab2 = 1.0 / (a2 * b2 * a2 * b2)
    # ego half-width across the centre line, h_1(n_perp) = sqrt(a1^2 (e.v1)^2 + b1^2 (e.u1)^2),
    # the offset at which the reduced discriminant ae1 - o^2 / (a1 b1)^2 vanishes
    w = a1 * b1 * math.sqrt(ae1)
    best = math.inf
    for j in range(3):  # |k| = 0, 1, 2: the centre line, then the pairs at w/3 and 2w/3
        o = j * w / 3.0
        disc2 = ae2 - o * o * iab2
        if disc2 < 0.0:
            break  # the obstacle's discriminant decreases with |o|: wider lines miss too
        r1 = math.sqrt(max(ae1 - o * o * iab1, 0.0)) * inv_ae1
        r2 = math.sqrt(disc2) * inv_ae2
        m1 = o * be1 * inv_ae1
        m2 = d - o * be2 * inv_ae2
        # line +k: chord midpoints -o be / ae (ego) and d - o be / ae (obstacle)
        best = min(best, _facing_gap(-m1 - r1, -m1 + r1, m2 - r2, m2 + r2))
        if j > 0:  # line -k: the midpoints mirror about the centres
            m2 = d + o * be2 * inv_ae2
            best = min(best, _facing_gap(m1 - r1, m1 + r1, m2 - r2, m2 + r2))
    return best


@njit(cache=True)
def obstacle_gaps(ego_x, ego_y, ego_th, ego_a, ego_b, obstacles, approx, out):
    """Gap from the ego ellipse to each obstacle [m].

    Args:
        ego_x: ego centre, first coordinate of the caller's planar frame [m].
        ego_y: ego centre, second coordinate [m].
        ego_th: ego heading in that frame [rad].
        ego_a: ego semi-axis along its heading [m].
        ego_b: ego semi-axis across its heading [m].
        obstacles: (K, 7) rows ``[x, y, theta, v_x, v_y, a, b]`` of
            :mod:`ga_drive_env.obstacles` in the same frame [m, m, rad, m/s, m/s, m, m].
        approx: True for :func:`ellipse_gap_approx` (planner), False for
            :func:`ellipse_gap` (env).
        out: (K,) written with the gaps [m].
    """
    for i in range(obstacles.shape[0]):
        ox = obstacles[i, IO_S]
        oy = obstacles[i, IO_Y]
        oth = obstacles[i, IO_THETA]
        oa = obstacles[i, IO_A]
        ob = obstacles[i, IO_B]
        if approx:
            out[i] = ellipse_gap_approx(ego_x, ego_y, ego_th, ego_a, ego_b, ox, oy, oth, oa, ob)
        else:
            out[i] = ellipse_gap(ego_x, ego_y, ego_th, ego_a, ego_b, ox, oy, oth, oa, ob)
