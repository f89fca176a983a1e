"""eq:GA_cost1 in CasADi symbols, with smooth stand-ins where the kernel is not differentiable.

The NMPC's objective follows :func:`ga_drive_env.kernels.cost.trajectory_cost` term by term
(same weights, bounds, stage sum and terminal cost). IPOPT needs derivatives, so where the
kernel's cost is not differentiable a stand-in takes its place; the NMPC always re-scores its
solution with the kernel itself, so the stand-ins steer the search and never the reported
cost. Each is listed here and in docs/optimality.md:

1. ``soft_exp`` is reproduced exactly: ``exp`` clamped to [-50, 50] and continued linearly
   above 50. It is C1 (value and slope match at the cap); only its second derivative jumps,
   at an exponent of 50, far from any optimum (the exponent is 1 at a bound).
2. ``Z_obs = max(gap, 0)``: for ``gap >= 0`` the penalty ``p / (gap + eps)`` is the kernel's;
   below 0 the stand-in continues along its tangent, ``p / eps - p gap / eps^2``, instead of
   the kernel's flat ``p / eps``, so an overlapping iterate still has a gradient pointing out
   of the obstacle. Equal to the kernel for every gap >= 0, above it for overlaps.
3. The five-line gap (:func:`ga_drive_env.kernels.ellipse.ellipse_gap_approx`):
   (a) the shortest of the five line gaps becomes a soft minimum,
   ``m - tau ln sum exp(-(g_i - m) / tau)`` with ``tau = GAP_SOFTMIN`` (1 cm), below the
   hard minimum by at most ``tau ln 5`` (1.6 cm); (b) a line that misses the obstacle is not
   dropped (a jump of the kernel's minimum) but kept with its obstacle chord shrunk
   smoothly to a point and its gap raised by ``MISS_SLOPE`` times how far it misses, so it
   leaves the soft minimum continuously; (c) the obstacle's chord half-length
   ``sqrt(disc)`` uses a smooth positive part of ``disc`` (width ``DISC_SMOOTH``), as the
   square root's slope is infinite where a line grazes the obstacle; (d) the centre distance
   is regularised by ``1e-9 m^2`` at coincident centres. The facing gap on each line,
   ``max(t1_in, t2_in) - min(t1_out, t2_out)``, is the kernel's own (that one expression
   covers its three cases) and keeps its kinks where chord ends align.
4. The rate bounds, which the kernel enforces by clipping the inputs before integrating them,
   are bounds on the decision variables, so no clip is needed; the soft constraints on the
   inputs (Z_7..Z_10) are the kernel's.

Obstacle abscissae are unwrapped once per solve, relative to the ego's abscissa at the start
(the kernel wraps every difference to (-L/2, L/2]); they differ only for an obstacle half a
lap away, where the penalty is below 0.15 / 225 per second.
"""

from __future__ import annotations

import casadi as ca

from ga_drive_env.cost import CostKernelParams
from ga_drive_env.kernels.cost import EXP_CAP
from ga_drive_env.kernels.fastmath import EXP_LIMIT
from ga_drive_env.kernels.obstacles import IO_A, IO_B, IO_S, IO_THETA, IO_Y
from ga_drive_env.state import (
    IU_DDELTA,
    IU_DTAU,
    IX_DELTA,
    IX_OMEGA,
    IX_PSI,
    IX_S,
    IX_TAU,
    IX_VX,
    IX_VY,
    IX_Y,
)

GAP_SOFTMIN = 0.01
"""Temperature of the soft minimum over the five line gaps [m]."""
MISS_SLOPE = 10.0
"""Gap added per unit of relative miss, -disc / ae, of a line that misses the obstacle [m]."""
DISC_SMOOTH = 1e-4
"""Width of the smooth positive part of a line's obstacle discriminant [1/m^2]."""
CENTRE_EPS = 1e-9
"""Added to the squared centre distance, so coincident centres stay differentiable [m^2]."""


def soft_exp(arg):
    """The kernel's ``soft_exp``: exp clamped to [-EXP_LIMIT, EXP_CAP], linear above the cap."""
    return ca.exp(ca.fmin(ca.fmax(arg, -EXP_LIMIT), EXP_CAP)) * (1.0 + ca.fmax(arg - EXP_CAP, 0.0))


def smooth_positive(x, width):
    """``max(x, 0)`` smoothed over ``width``: (x + sqrt(x^2 + width^2)) / 2."""
    return 0.5 * (x + ca.sqrt(x * x + width * width))


def _line_coefficients(ex, ey, th, a, b):
    """``(ae, be)`` of :func:`ga_drive_env.kernels.ellipse._line_coefficients` [1/m^2]."""
    c, s = ca.cos(th), ca.sin(th)
    eu = ex * c + ey * s
    ev = -ex * s + ey * c
    ia2, ib2 = 1.0 / (a * a), 1.0 / (b * b)
    return eu * eu * ia2 + ev * ev * ib2, eu * ev * (ib2 - ia2)


def gap_standin(cy1, th1, a1, b1, cx2, cy2, th2, a2, b2):
    """Smooth stand-in of the five-line gap from the ego at (0, cy1) to an obstacle [m].

    Same arguments as :func:`ga_drive_env.kernels.ellipse.ellipse_gap_approx` with the ego's
    abscissa at 0 (stand-ins 3a-3d of the module docstring).
    """
    dx, dy = cx2, cy2 - cy1
    d = ca.sqrt(dx * dx + dy * dy + CENTRE_EPS)
    ex, ey = dx / d, dy / d
    ae1, be1 = _line_coefficients(ex, ey, th1, a1, b1)
    ae2, be2 = _line_coefficients(ex, ey, th2, a2, b2)
    iab1 = 1.0 / (a1 * b1 * a1 * b1)
    iab2 = 1.0 / (a2 * b2 * a2 * b2)
    w = a1 * b1 * ca.sqrt(ae1)
    gaps = []
    for j in range(3):
        o = j * w / 3.0
        disc2 = ae2 - o * o * iab2
        r1 = ca.sqrt(ae1 - o * o * iab1) / ae1  # > 0: |o| <= 2 w / 3 < w
        r2 = ca.sqrt(smooth_positive(disc2, DISC_SMOOTH)) / ae2
        miss = MISS_SLOPE * smooth_positive(-disc2, DISC_SMOOTH) / ae2
        m1 = o * be1 / ae1
        for sign in ((1.0,) if j == 0 else (1.0, -1.0)):
            c1 = -sign * m1  # chord midpoints on line sign * k
            c2 = d - sign * o * be2 / ae2
            facing = ca.fmax(c1 - r1, c2 - r2) - ca.fmin(c1 + r1, c2 + r2)
            gaps.append(facing + (miss if j > 0 else 0.0))
    g = ca.vertcat(*gaps)
    low = ca.mmin(g)
    return low - GAP_SOFTMIN * ca.log(ca.sum1(ca.exp(-(g - low) / GAP_SOFTMIN)))


def obstacle_penalty(gap, c: CostKernelParams):
    """L_Obs of one obstacle [1/s]: the kernel's for gap >= 0, its tangent below (stand-in 2)."""
    inside = c.p_obs / c.eps_obs - c.p_obs / (c.eps_obs * c.eps_obs) * gap
    return ca.if_else(gap >= 0.0, c.p_obs / (ca.fmax(gap, 0.0) + c.eps_obs), inside)


def stage_terms(x, u, v_ref, theta_c, obstacles, c: CostKernelParams, terminal: bool):
    """One summand of eq:GA_cost1 (or eq:GA_cost6 when ``terminal``) [-].

    Args:
        x: (NX,) state, its abscissa in the frame of ``obstacles``.
        u: (NU,) input (ignored when ``terminal``).
        v_ref: reference speed [m/s].
        theta_c: road heading at the state [rad].
        obstacles: list of (NO,) obstacle rows at this step, abscissae unwrapped.
        c: cost kernel parameters.
        terminal: no input terms (eq:GA_cost6).
    """
    y, delta, tau = x[IX_Y], x[IX_DELTA], x[IX_TAU]
    dv = x[IX_VX] - v_ref
    l_state = (c.w2 * y * y + c.w4 * dv * dv + c.w5 * x[IX_VY] ** 2 + c.w6 * x[IX_OMEGA] ** 2
               + c.w7 * delta * delta + c.w8 * tau * tau)  # eq:GA_cost2
    l_cnstr = (soft_exp(1.0 - c.p_yl * (y - c.b_yl)) + soft_exp(1.0 - c.p_yh * (c.b_yh - y))
               + soft_exp(1.0 - c.p_delta * (delta - c.delta_min))
               + soft_exp(1.0 - c.p_delta * (c.delta_max - delta))
               + soft_exp(1.0 - c.p_tau * (tau - c.tau_min))
               + soft_exp(1.0 - c.p_tau * (c.tau_max - tau)))  # eq:GA_cost4, Z_1..Z_6
    l_obs = 0.0
    th_ego = x[IX_PSI] - theta_c
    for row in obstacles:  # eq:GA_cost5
        gap = gap_standin(y, th_ego, c.ego_a, c.ego_b, row[IO_S] - x[IX_S], row[IO_Y],
                          row[IO_THETA], row[IO_A], row[IO_B])
        l_obs = l_obs + obstacle_penalty(gap, c)
    if terminal:
        return (0.5 * l_state + l_cnstr + l_obs) * c.dt
    u1, u2 = u[IU_DDELTA], u[IU_DTAU]
    l_input = c.s1 * u1 * u1 + c.s2 * u2 * u2  # eq:GA_cost3
    l_cnstr_u = (soft_exp(1.0 - c.p_u1 * (u1 - c.ddelta_min))
                 + soft_exp(1.0 - c.p_u1 * (c.ddelta_max - u1))
                 + soft_exp(1.0 - c.p_u2 * (u2 - c.dtau_min))
                 + soft_exp(1.0 - c.p_u2 * (c.dtau_max - u2)))  # eq:GA_cost4, Z_7..Z_10
    return (0.5 * l_state + 0.5 * l_input + l_cnstr + l_cnstr_u + l_obs) * c.dt
