"""Single-track vehicle in curvilinear coordinates (paper eq:GA_model), RK4 integration.

| symbol   | meaning                                            | unit  | paper label  |
|----------|----------------------------------------------------|-------|--------------|
| x        | state [s, y, psi, V_x, V_y, omega, delta, tau]     | SI    | eq:GA_model2 |
| u        | input [d(delta)/dt, d(tau)/dt]                     | SI    | eq:GA_model2 |
| theta_c  | road heading at s                                  | rad   | eq:CHS_2     |
| kappa    | road curvature theta'_cs at s                      | 1/m   | eq:CHS_2     |
| F_fc/rc  | front/rear lateral tyre force (one tyre)           | N     | eq:GA_model3 |
| F_rl     | rear longitudinal force, tau / R_r (one tyre)      | N     | eq:GA_model  |
| F_aero   | c_aero V_x |V_x|                                   | N     | eq:GA_model  |

Where we add to the paper (each only matters where the paper's model is undefined):

* ``s_dot`` divides by ``max(1 - kappa y, 0.1)``: the curvilinear frame is singular at the
  centre of curvature, which a wild planner rollout can reach.
* Brake torque fades linearly to zero below ``V_BRAKE_FADE``: brakes stop a car, they do not
  drive it backwards, as ``F_rl = tau / R_r`` would at rest.
* delta and tau are actuator states: their rates are zero when pushing past the bounds, and
  each step ends by clipping them to the bounds (actuator saturation, not a wrap).
* ``integrate`` sub-divides a step when the lateral tyre dynamics (time constant about
  ``M (V_x + eps) / (4 B C D)``) would make explicit RK4 unstable; see ``n_stable_substeps``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from numba import njit

from ga_drive_env.kernels.chs import heading_curvature
from ga_drive_env.kernels.tire import lateral_force, slip_angles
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
    NX,
)

V_BRAKE_FADE = 0.5
"""Below this speed brake torque fades linearly to zero [m/s]."""
MIN_FRAME_SCALE = 0.1
"""Lower guard on 1 - kappa * y in s_dot [-]."""
RK4_STABLE_STEP = 2.5
"""Largest |lambda| dt kept for explicit RK4 (its real-axis limit is 2.785) [-]."""


class VehicleKernelParams(NamedTuple):
    """Flat, numba-friendly copy of :class:`VehicleParams` (SI units, see there)."""

    m: float
    j: float
    l_f: float
    l_r: float
    r_r: float
    c_aero: float
    eps0: float
    fz: float
    b: float
    c: float
    e: float
    mu: float
    delta_max: float
    tau_min: float
    tau_max: float
    ddelta_max: float
    dtau_max: float


@njit(cache=True)
def with_friction(p, mu):
    """``p`` with the tyre-road friction ``mu`` [-] (the batched env's sub-envs differ in it)."""
    return VehicleKernelParams(p.m, p.j, p.l_f, p.l_r, p.r_r, p.c_aero, p.eps0, p.fz, p.b, p.c,
                               p.e, mu, p.delta_max, p.tau_min, p.tau_max, p.ddelta_max,
                               p.dtau_max)


@njit(cache=True, inline="always")
def body_rates(y, vx, vy, omega, tau, s_e, c_e, s_d, c_d, kappa, tyre_forces, p):
    """eq:GA_model without the actuators: the rates of s, y, psi, V_x, V_y, omega.

    The plant and the planners share this function and :func:`actuator_rates` (one model);
    the plant passes exact Pacejka forces and ``math`` sines, the planners tabulated forces
    and polynomial sines (:mod:`planners.kernels.planner_model`). Branch-free, so a loop
    over candidates that calls it vectorises.

    Args:
        y: lateral offset [m].
        vx: longitudinal speed [m/s].
        vy: lateral speed [m/s].
        omega: yaw rate [rad/s].
        tau: torque on each rear wheel [N m].
        s_e: sin(psi - theta_c), theta_c the road heading at ``s`` [-].
        c_e: cos(psi - theta_c) [-].
        s_d: sin(delta) [-].
        c_d: cos(delta) [-].
        kappa: road curvature at ``s`` [1/m].
        tyre_forces: ``(f_fc, f_rc)``, the lateral force of one front and of one rear tyre
            (eq:GA_model3) [N].
        p: :class:`ga_drive_env.vehicle.VehicleKernelParams`.

    Returns:
        ``(s', y', psi', V_x', V_y', omega')`` [SI].
    """
    f_fc, f_rc = tyre_forces
    # cos(theta_c) (V_x cos psi - V_y sin psi) + sin(theta_c) (...) = V_x cos(e) - V_y sin(e)
    s_dot = (vx * c_e - vy * s_e) / max(1.0 - kappa * y, MIN_FRAME_SCALE)
    y_dot = vx * s_e + vy * c_e
    # & rather than and: a short-circuit branch stops the vectorisation
    fade = max(vx, 0.0) / V_BRAKE_FADE if (tau < 0.0) & (vx < V_BRAKE_FADE) else 1.0
    f_rl = tau / p.r_r * fade
    f_aero = p.c_aero * vx * abs(vx)
    vx_dot = omega * vy + (2.0 * f_rl - 2.0 * f_fc * s_d - f_aero) / p.m
    vy_dot = -omega * vx + (2.0 * f_rc + 2.0 * f_fc * c_d) / p.m
    omega_dot = 2.0 / p.j * (-f_rc * p.l_r + f_fc * p.l_f * c_d)
    return s_dot, y_dot, omega, vx_dot, vy_dot, omega_dot


@njit(cache=True, inline="always")
def actuator_rates(delta, tau, ddelta, dtau, p):
    """Rates of delta and tau [rad/s, N m/s]: the inputs, zero when pushing past a bound."""
    steer_stop = (((delta >= p.delta_max) & (ddelta > 0.0))
                  | ((delta <= -p.delta_max) & (ddelta < 0.0)))
    torque_stop = ((tau >= p.tau_max) & (dtau > 0.0)) | ((tau <= p.tau_min) & (dtau < 0.0))
    return 0.0 if steer_stop else ddelta, 0.0 if torque_stop else dtau


@njit(cache=True)
def derivatives(x, u, theta_c, kappa, p, out):
    """Write dx/dt of eq:GA_model, with the exact Pacejka tyres, into ``out`` (NX,).

    Args:
        x: (NX,) state, layout of :mod:`ga_drive_env.state`.
        u: (NU,) input [rad/s, N m/s].
        theta_c: road heading at ``x[IX_S]`` [rad].
        kappa: road curvature at ``x[IX_S]`` [1/m].
        p: :class:`ga_drive_env.vehicle.VehicleKernelParams`.
        out: (NX,) written with the time derivative.
    """
    vx = x[IX_VX]
    delta = x[IX_DELTA]
    e_psi = x[IX_PSI] - theta_c
    alpha_f, alpha_r = slip_angles(vx, x[IX_VY], x[IX_OMEGA], delta, p)
    r = body_rates(x[IX_Y], vx, x[IX_VY], x[IX_OMEGA], x[IX_TAU], math.sin(e_psi),
                   math.cos(e_psi), math.sin(delta), math.cos(delta), kappa,
                   (lateral_force(alpha_f, p), lateral_force(alpha_r, p)), p)
    out[IX_S], out[IX_Y], out[IX_PSI], out[IX_VX], out[IX_VY], out[IX_OMEGA] = r
    out[IX_DELTA], out[IX_TAU] = actuator_rates(delta, x[IX_TAU], u[IU_DDELTA], u[IU_DTAU], p)


@njit(cache=True)
def _stage(x, u, track, p, out):
    theta_c, kappa = heading_curvature(track, x[IX_S])
    derivatives(x, u, theta_c, kappa, p, out)


@njit(cache=True)
def rk4_step(x, u, dt, track, p, out, work):
    """One classical RK4 step of ``dt`` [s] with ``u`` held; ``out`` may alias ``x``.

    Args:
        x: (NX,) state.
        u: (NU,) input, constant over the step.
        dt: step [s].
        track: :class:`ga_drive_env.kernels.chs.TrackTable`.
        p: vehicle kernel parameters.
        out: (NX,) next state.
        work: (5, NX) scratch (k1..k4 and the stage state).
    """
    k1 = work[0]
    k2 = work[1]
    k3 = work[2]
    k4 = work[3]
    xs = work[4]
    _stage(x, u, track, p, k1)
    for i in range(NX):
        xs[i] = x[i] + 0.5 * dt * k1[i]
    _stage(xs, u, track, p, k2)
    for i in range(NX):
        xs[i] = x[i] + 0.5 * dt * k2[i]
    _stage(xs, u, track, p, k3)
    for i in range(NX):
        xs[i] = x[i] + dt * k3[i]
    _stage(xs, u, track, p, k4)
    for i in range(NX):
        out[i] = x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    out[IX_DELTA] = min(max(out[IX_DELTA], -p.delta_max), p.delta_max)
    out[IX_TAU] = min(max(out[IX_TAU], p.tau_min), p.tau_max)


@njit(cache=True)
def stiffness_rate(vx, p):
    """Upper estimate of the fastest lateral/yaw eigenvalue magnitude [1/s].

    Linearising eq:GA_model3 at zero slip (slope B C D) gives a V_y rate 4 B C D / (M v) and a
    yaw rate 2 B C D (l_f^2 + l_r^2) / (J v), with v = V_x + eps; their sum bounds |lambda|.
    """
    v = max(vx, 0.0) + p.eps0 * math.exp(-max(vx, 0.0))
    bcd = p.b * p.c * p.mu * p.fz
    return bcd * (4.0 / p.m + 2.0 * (p.l_f * p.l_f + p.l_r * p.l_r) / p.j) / v


@njit(cache=True)
def n_stable_substeps(vx, dt, p):
    """Smallest number of RK4 sub-steps of ``dt`` [s] that keeps |lambda| h <= 2.5.

    1 for a non-finite speed: the step then yields NaN, which the env reports, instead of
    ``int(nan)``, which is undefined.
    """
    n = math.ceil(dt * stiffness_rate(vx, p) / RK4_STABLE_STEP)
    return max(int(n), 1) if math.isfinite(n) else 1


@njit(cache=True)
def integrate(x, u, dt, n_sub, track, p, out, work):
    """Advance ``x`` by ``n_sub`` RK4 steps of ``dt`` [s] (more where stiffness requires).

    Each nominal step is split into ``n_stable_substeps`` equal parts when the speed is low
    enough for explicit RK4 to be unstable at ``dt``; at the plant's 0.01 s step
    (docs/design.md §3.4) this only happens below about 1 m/s.

    Args:
        x: (NX,) state at the start.
        u: (NU,) input held over the interval.
        dt: nominal step [s].
        n_sub: number of nominal steps.
        track: track table.
        p: vehicle kernel parameters.
        out: (NX,) state at the end; may alias ``x``.
        work: (5, NX) scratch.
    """
    out[:] = x
    for _ in range(n_sub):
        m = n_stable_substeps(out[IX_VX], dt, p)
        h = dt / m
        for _ in range(m):
            rk4_step(out, u, h, track, p, out, work)


@njit(cache=True)
def rollout(x0, inputs, dt, n_sub, track, p, states, work):
    """Trajectory under a sequence of held inputs.

    Args:
        x0: (NX,) initial state.
        inputs: (N, NU) input of each interval [rad/s, N m/s].
        dt: model step [s]; each interval lasts ``n_sub * dt``.
        n_sub: model steps per interval.
        track: track table.
        p: vehicle kernel parameters.
        states: (N + 1, NX) written with the state at each interval boundary.
        work: (5, NX) scratch.
    """
    states[0] = x0
    for k in range(inputs.shape[0]):
        integrate(states[k], inputs[k], dt, n_sub, track, p, states[k + 1], work)

