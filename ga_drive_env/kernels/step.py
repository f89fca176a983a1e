"""One env control period in one kernel call: plant, obstacles, clearances, cost, status.

Fusing the pieces keeps Python out of the env's hot loop (docs/design.md §12: the env must step far
faster than highway-env); each piece is a kernel of its own module.

Status codes returned by :func:`control_step`:

| code | meaning                                       |
|------|-----------------------------------------------|
| 0    | running                                       |
| 1    | collision: an accurate gap below zero         |
| 2    | off road: y beyond the road edge at s         |
| 3    | loss of control: heading error, sideslip, NaN |
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ga_drive_env.kernels.chs import heading_curvature, width_offsets, wrap_angle
from ga_drive_env.kernels.clearance import ego_clearances
from ga_drive_env.kernels.cost import road_stage_cost
from ga_drive_env.kernels.friction import friction_at
from ga_drive_env.kernels.obstacles import propagate
from ga_drive_env.kernels.vehicle import integrate, with_friction
from ga_drive_env.state import IX_PSI, IX_S, IX_VX, IX_VY, IX_Y, NX

RUNNING, COLLISION, OFF_ROAD, LOSS_OF_CONTROL = 0, 1, 2, 3
STATUS_NAMES = (None, "collision", "off_road", "loss_of_control")

MAX_HEADING_ERROR = 0.5 * math.pi
"""Loss of control: heading error to the road beyond 90 degrees [rad]."""
MAX_SIDESLIP = math.radians(45.0)
"""Loss of control: body sideslip atan2(V_y, V_x) beyond this while moving [rad]."""
SIDESLIP_MIN_SPEED = 2.0
"""Sideslip is only judged above this speed [m/s]."""


@njit(cache=True)
def status_of(x, gaps, track, half_width):
    """Status code of a state (see the module table).

    Off road: ``y`` beyond the left edge ``half_width + dw_left(s)`` or the right edge
    ``-(half_width + dw_right(s))`` (``half_width`` is the nominal road's, the offsets the
    table's; for a constant road exactly ``|y| > half_width``).
    """
    for j in range(gaps.shape[0]):
        if gaps[j] < 0.0:
            return COLLISION
    dw_left, dw_right = width_offsets(track, x[IX_S])
    if x[IX_Y] > half_width + dw_left or -x[IX_Y] > half_width + dw_right:
        return OFF_ROAD
    theta_c, _ = heading_curvature(track, x[IX_S])
    e_psi = wrap_angle(x[IX_PSI] - theta_c)
    speed = math.hypot(x[IX_VX], x[IX_VY])
    if abs(e_psi) > MAX_HEADING_ERROR or (
            speed > SIDESLIP_MIN_SPEED and abs(math.atan2(x[IX_VY], x[IX_VX])) > MAX_SIDESLIP):
        return LOSS_OF_CONTROL
    return RUNNING


@njit(cache=True)
def control_step(x, u, plant_dt, n_sub, track, p, work, obstacles_t0, time, obstacles, xy,
                 ego_a, ego_b, gaps, cost, v_ref, period, half_width, mu_s, mu_values):
    """Advance the world by one control period; returns (stage cost * period, status).

    Args:
        x: (NX,) plant state, advanced in place (restored if the plant goes non-finite).
        u: (NU,) input rates held over the period [rad/s, N m/s].
        plant_dt: plant RK4 step [s].
        n_sub: plant steps per period.
        track: track table.
        p: plant vehicle kernel parameters; their friction is the road's away from patches.
        work: (6, NX) scratch; row 5 keeps the previous state.
        obstacles_t0: (K, 7) obstacles at t = 0.
        time: time at the end of the period [s].
        obstacles: (K, 7) written with the obstacles at ``time``.
        xy: (n, 2) world centreline table.
        ego_a: ego semi-axis along its heading [m].
        ego_b: ego semi-axis across [m].
        gaps: (K,) written with the accurate gaps [m].
        cost: cost kernel parameters (GA-MPC's weights).
        v_ref: reference speed [m/s].
        period: control period [s].
        half_width: half the road width [m].
        mu_s: (B,) friction breakpoints along the road [m] (empty: ``p.mu`` everywhere).
        mu_values: (B,) friction at each breakpoint [-] (see ``kernels/friction.py``).
    """
    previous = work[5]
    previous[:] = x
    for _ in range(n_sub):  # friction where each plant step starts (uniform: p itself)
        mu = friction_at(p.mu, mu_s, mu_values, track.length, x[IX_S])
        integrate(x, u, plant_dt, 1, track, with_friction(p, mu), x, work[:5])
    finite = True
    for i in range(NX):
        if not math.isfinite(x[i]):
            finite = False
    if not finite:
        x[:] = previous
    propagate(obstacles_t0, time, track.length, obstacles)
    ego_clearances(x, obstacles, xy, track, ego_a, ego_b, gaps)
    step_cost = road_stage_cost(x, u, v_ref, gaps, track, cost, period)
    status = status_of(x, gaps, track, half_width) if finite else LOSS_OF_CONTROL
    return step_cost, status


def make_work() -> np.ndarray:
    """Scratch for :func:`control_step`."""
    return np.empty((6, NX))
