"""The planners' model (eq:GA_model) written in CasADi symbols, for the gradient NMPC.

Transcribes :mod:`planners.kernels.planner_model` (RK4 at ``model_dt``, sub-stepped from the
eigenvalue rule, on the plant's :func:`ga_drive_env.kernels.vehicle.body_rates`) with three
differences, each because a symbolic, differentiable expression is needed:

* **Exact Pacejka** (eq:GA_model3) with ``atan``/``sin``, where the planners interpolate a
  table of it (largest error 0.016 N of D = 2060 N); and exact ``sin``/``cos``/``exp`` where
  the planners use polynomials (within 1e-14). The exact-formula twin of the planner model is
  therefore :func:`ga_drive_env.kernels.vehicle.rk4_step` stepped with the planner's sub-step
  rule; this model reproduces that twin to 1e-6, and the table's own deviation is measured
  separately (``tests/unit/test_nmpc.py``).
* **Sub-steps as parameters.** The planner splits each model step into
  ``n_substeps(V_x)`` RK4 steps, an integer that jumps with the speed. Here every model step
  takes ``max_sub`` RK4 steps whose lengths ``h`` are parameters of the problem: ``dt / n``
  for the first ``n`` and 0 for the rest (an RK4 step of length 0 is the identity, exactly).
  The counts come from the guess the solver starts from and are re-checked on its solution
  (:mod:`planners.nmpc.problem`).
* **Actuator saturation dropped.** The planner stops the delta and tau rates at their
  bounds and clips both after every step; the NMPC has hard bounds on delta and tau at every
  node instead. delta and tau are linear in time within an interval (constant rates), so
  in-bound nodes keep every RK4 stage in bounds and the stop and the clip never act.

The frame guard ``max(1 - kappa y, 0.1)``, the brake fade below 0.5 m/s and the drag
``c V_x |V_x|`` are the planner's own expressions: continuous, piecewise smooth (the guard is
never active within the road's bounds, the fade's kink lies at walking pace).

The road heading and curvature come from the same uniform table the planners interpolate
(:meth:`ga_drive_env.tracks.track.Track.table`), as CasADi linear interpolants over two laps
(the heading continued by 2 pi), so the abscissa needs no wrap within a horizon.

| symbol  | meaning                                             | unit |
|---------|-----------------------------------------------------|------|
| x, u    | state and input, layout of ga_drive_env.state       | SI   |
| h       | (n_steps * n_sub * max_sub,) RK4 step lengths       | s    |
| s_w     | abscissa relative to the lap start of the solve     | m    |
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from ga_drive_env.kernels.chs import TrackTable
from ga_drive_env.kernels.vehicle import MIN_FRAME_SCALE, V_BRAKE_FADE, VehicleKernelParams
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
    NU,
    NX,
)
from planners.kernels.planner_model import n_substeps

MAX_SUBSTEPS = 8
"""Most RK4 sub-steps of one 0.06 s model step under the eigenvalue rule (at rest) [-]."""


def road_function(track: TrackTable) -> ca.Function:
    """``s_w [m] -> (theta_c [rad], kappa [1/m])``: the planners' track table over two laps.

    One linear interpolant with two outputs (one call per RK4 stage); the heading is
    continued by 2 pi over the second lap (module docstring).
    """
    n = track.theta.shape[0]
    grid = np.arange(2 * n - 1) * track.ds
    theta = np.concatenate((track.theta, track.theta[1:] + (track.theta[-1] - track.theta[0])))
    kappa = np.concatenate((track.kappa, track.kappa[1:]))
    values = np.column_stack((theta, kappa)).ravel()  # the outputs run fastest
    opts = {"lookup_mode": "exact"}  # a uniform grid: the cell is computed, not searched
    return ca.interpolant("road", "linear", [grid], values, opts)


def lateral_force(alpha, p: VehicleKernelParams):
    """eq:GA_model3, exact: -D sin(C atan(B a + E (atan(B a) - B a))) [N]."""
    ba = p.b * alpha
    return -p.mu * p.fz * ca.sin(p.c * ca.atan(ba + p.e * (ca.atan(ba) - ba)))


def rates(x, u, theta_c, kappa, p: VehicleKernelParams):
    """dx/dt of eq:GA_model (NX,) as the plant's ``body_rates`` computes it, exact tyres.

    The actuator rates are the inputs themselves (saturation: module docstring).
    """
    vx, vy, omega = x[IX_VX], x[IX_VY], x[IX_OMEGA]
    delta, tau, y = x[IX_DELTA], x[IX_TAU], x[IX_Y]
    inv = 1.0 / (vx + p.eps0 * ca.exp(-vx))  # eq:GA_model4
    f_fc = lateral_force((vy + p.l_f * omega) * inv - delta, p)
    f_rc = lateral_force((vy - p.l_r * omega) * inv, p)
    e = x[IX_PSI] - theta_c
    s_e, c_e = ca.sin(e), ca.cos(e)
    s_d, c_d = ca.sin(delta), ca.cos(delta)
    s_dot = (vx * c_e - vy * s_e) / ca.fmax(1.0 - kappa * y, MIN_FRAME_SCALE)
    y_dot = vx * s_e + vy * c_e
    fade = ca.if_else(ca.logic_and(tau < 0.0, vx < V_BRAKE_FADE),
                      ca.fmax(vx, 0.0) / V_BRAKE_FADE, 1.0)
    f_rl = tau / p.r_r * fade
    f_aero = p.c_aero * vx * ca.fabs(vx)
    vx_dot = omega * vy + (2.0 * f_rl - 2.0 * f_fc * s_d - f_aero) / p.m
    vy_dot = -omega * vx + (2.0 * f_rc + 2.0 * f_fc * c_d) / p.m
    omega_dot = 2.0 / p.j * (-f_rc * p.l_r + f_fc * p.l_f * c_d)
    return ca.vertcat(s_dot, y_dot, omega, vx_dot, vy_dot, omega_dot, u[IU_DDELTA], u[IU_DTAU])


def rates_function(road: ca.Function, p: VehicleKernelParams) -> ca.Function:
    """``f(x_w, u) -> dx/dt`` with ``x_w``'s abscissa s_w relative to the solve's lap start."""
    x = ca.SX.sym("x", NX)
    u = ca.SX.sym("u", NU)
    theta_kappa = road(x[IX_S])
    return ca.Function("rates", [x, u], [rates(x, u, theta_kappa[0], theta_kappa[1], p)])


def interval_function(road: ca.Function, p: VehicleKernelParams, n_sub: int,
                      max_sub: int) -> ca.Function:
    """``F(x, u, h) -> x+``: one horizon step of ``n_sub`` model steps, u held.

    ``h`` (n_sub * max_sub,) are the RK4 step lengths of each model step's ``max_sub``
    sub-steps [s]; a zero length leaves the state as it is.
    """
    f = rates_function(road, p)
    x0 = ca.SX.sym("x", NX)
    u = ca.SX.sym("u", NU)
    h = ca.SX.sym("h", n_sub * max_sub)
    x = x0
    for i in range(n_sub * max_sub):
        k1 = f(x, u)
        k2 = f(x + 0.5 * h[i] * k1, u)
        k3 = f(x + 0.5 * h[i] * k2, u)
        k4 = f(x + h[i] * k3, u)
        x = x + h[i] / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return ca.Function("interval", [x0, u, h], [x])


def substep_counts(states: np.ndarray, model_dt: float, p: VehicleKernelParams) -> np.ndarray:
    """(n,) the planner's sub-step counts at the given model-step start states (n, NX) [-]."""
    return np.array([int(n_substeps(float(v), model_dt, p)) for v in states[:, IX_VX]])


def step_lengths(counts: np.ndarray, model_dt: float, max_sub: int) -> np.ndarray:
    """(len(counts) * max_sub,) RK4 lengths: model_dt / n for the first n sub-steps, then 0."""
    h = np.zeros((counts.shape[0], max_sub))
    for j, n in enumerate(counts):
        h[j, :n] = model_dt / n
    return h.ravel()


def model_step_states(x0: np.ndarray, inputs: np.ndarray, interval: ca.Function,
                      counts: np.ndarray, model_dt: float, n_sub: int,
                      max_sub: int) -> np.ndarray:
    """States (N + 1, NX) at the horizon steps of this model (numeric, for tests).

    Args:
        x0: (NX,) initial state, ``s`` relative to the road functions' origin.
        inputs: (N, NU) held inputs [rad/s, N m/s].
        interval: :func:`interval_function` of ``n_sub`` model steps and ``max_sub``.
        counts: (N * n_sub,) sub-steps of each model step.
        model_dt: model step [s].
        n_sub: model steps per horizon step.
        max_sub: sub-steps per model step in ``interval``.
    """
    h = step_lengths(counts, model_dt, max_sub).reshape(inputs.shape[0], -1)
    states = np.empty((inputs.shape[0] + 1, NX))
    states[0] = x0
    for k in range(inputs.shape[0]):
        states[k + 1] = np.asarray(interval(states[k], inputs[k], h[k])).ravel()
    return states


def lap_origin(s: float, length: float) -> float:
    """Start of the lap that contains abscissa ``s`` [m]: ``L floor(s / L)``."""
    return length * math.floor(s / length)
