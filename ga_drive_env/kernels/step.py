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

from numba import njit

from ga_drive_env.kernels.chs import heading_curvature, width_offsets, wrap_angle
from ga_drive_env.kernels.clearance import ego_clearances
from ga_drive_env.kernels.cost import road_stage_cost
from ga_drive_env.kernels.friction import road_friction
from ga_drive_env.kernels.obstacles import propagate
from ga_drive_env.kernels.vehicle import integrate, with_friction
from ga_drive_env.state import IX_PSI, IX_S, IX_VX, IX_VY, IX_Y, NX

RUNNING, COLLISION, OFF_ROAD, LOSS_OF_CONTROL = 0, 1, 2, 3
STATUS_NAMES = (None, "collision", "off_road", "loss_of_control")
WORK_ROWS = 6
"""Rows of one car's scratch in :func:`control_step`: five for the RK4, one previous state."""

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
def control_step(i, world, cars, params):
    """Advance car ``i``'s world by one control period; returns (stage cost * period, status).

    The plant state ``cars.states[i]`` advances under the input rates ``cars.inputs[i]``
    (and is restored if it goes non-finite; ``cars.works[i]`` row 5 keeps the previous
    state), on the road friction where each plant step starts; the obstacles move to
    ``cars.times[i]`` (the time at the end of the period) and the gaps are measured.

    Args:
        i: the car [-].
        world: :class:`ga_drive_env.kernels.episode.World`.
        cars: :class:`ga_drive_env.kernels.episode.Cars`.
        params: :class:`ga_drive_env.kernels.episode.EnvParams`.
    """
    sp = params.step
    track = params.track
    x = cars.states[i]
    u = cars.inputs[i]
    work = cars.works[i]
    k = world.n_obstacles[i]
    obstacles = world.obstacles[i, :k]
    gaps = world.gaps[i, :k]
    previous = work[5]
    previous[:] = x
    for _ in range(sp.n_sub):
        p = with_friction(params.vehicle, road_friction(world, i, track.length, x[IX_S]))
        integrate(x, u, sp.plant_dt, 1, track, p, x, work[:5])
    finite = True
    for j in range(NX):
        if not math.isfinite(x[j]):
            finite = False
    if not finite:
        x[:] = previous
    propagate(world.obstacles_t0[i, :k], cars.times[i], track.length, obstacles)
    ego_clearances(x, obstacles, params.xy, track, sp.ego_a, sp.ego_b, gaps)
    step_cost = road_stage_cost(x, u, cars.v_refs[i], gaps, track, params.cost, sp.period)
    status = status_of(x, gaps, track, sp.half_width) if finite else LOSS_OF_CONTROL
    return step_cost, status
