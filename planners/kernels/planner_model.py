"""The planners' integration of eq:GA_model: the plant's RK4 over a population in lockstep.

The planners integrate the plant's equations (:mod:`ga_drive_env.kernels.vehicle`)
with classical RK4, made cheaper in four ways; the prediction error against the plant is
bounded by ``tests/unit/test_model_prediction.py``:

* **Lockstep, structure of arrays**: all candidates advance one RK4 stage at a time, each
  state component a row of a ``(rows, P)`` work array, so the loops over candidates run on
  AVX vectors. Table look-ups (track, tyre) are gathers, which LLVM does not vectorise on
  this CPU; they run in a scalar loop of their own between two vectorised ones.
* **Polynomial sines and exponential** (:mod:`ga_drive_env.kernels.fastmath`), so those
  loops vectorise at all (within 1e-14 of ``math``).
* **Tabulated Pacejka**: ``F / D`` on a uniform grid of ``z = B alpha / (1 + |B alpha|)`` in
  [-1, 1] (fine near zero slip, covering every alpha), linearly interpolated: largest error
  0.016 N of D = 2060 N over alpha in [-3, 3], in place of two ``atan`` and a ``sin``.
* **Sub-steps from the eigenvalues** of the (V_y, omega) Jacobian at zero slip, the stiff
  part of this model, instead of the plant's bound by their sum (about twice as large):
  RK4 is stable for |lambda| h <= 2.616 in every direction of the left half-plane, we keep
  2.5. A 0.06 s step needs 1 sub-step from 4 m/s up (the plant's rule: from 8 m/s), 8 at rest.
  Each candidate takes its own number of sub-steps: all take the first together, the few
  that need more take the others in a smaller work array of their own, so the passes cost
  what the slow candidates need (the initial GA population has many braking to rest), not
  the whole population. A candidate's trajectory is bit-identical to what it would be alone.

RK4 with sub-steps was kept over an L-stable method without them (ROS2) for its prediction
error. The design is docs/design.md §9; the measurements behind each choice, and what was
tried and rejected, are in docs/tuning.md §4.

| symbol | meaning                                                 | unit |
|--------|---------------------------------------------------------|------|
| P      | candidates advanced together                            | -    |
| z      | B alpha / (1 + abs(B alpha)), the tyre table's abscissa | -    |
| J      | d(V_y', omega') / d(V_y, omega)                         | 1/s  |
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from ga_drive_env.kernels.chs import wrap_s
from ga_drive_env.kernels.fastmath import exp_clamped, sincos
from ga_drive_env.kernels.vehicle import RK4_STABLE_STEP, actuator_rates, body_rates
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

TYRE_TABLE_SIZE = 4097
"""Grid points of the tyre table over z in [-1, 1] [-]."""

# Rows of the (N_ROWS, P) work array of a population: one quantity per row, one candidate
# per column.
R_X = 0
"""Rows R_X .. R_X + NX - 1: the states."""
R_STAGE = R_X + NX
"""Rows of the state at which the current RK4 stage is evaluated."""
R_ACC = R_STAGE + NX
"""Rows of the running k1 + 2 k2 + 2 k3 + k4."""
R_K = R_ACC + NX
"""Rows of the rates at the stage state."""
R_H = R_K + NX
"""Sub-step of each candidate in the current pass, 0 when idle [s]."""
R_NSUB = R_H + 1
"""Sub-steps of each candidate in the current model step; 0 stops it for good [-]."""
R_U1 = R_NSUB + 1
"""Steering rate applied [rad/s]."""
R_U2 = R_U1 + 1
"""Torque rate applied [N m/s]."""
R_CELL_S = R_U2 + 1
"""Track-table coordinate of the stage state's s [-]."""
R_CELL_F = R_CELL_S + 1
"""Tyre-table coordinate of the front slip angle [-]."""
R_CELL_R = R_CELL_F + 1
"""Tyre-table coordinate of the rear slip angle [-]."""
R_THETA = R_CELL_R + 1
"""Road heading at the stage state [rad]."""
R_KAPPA = R_THETA + 1
"""Road curvature at the stage state [1/m]."""
R_FORCE_F = R_KAPPA + 1
"""Front tyre F / D [-]."""
R_FORCE_R = R_FORCE_F + 1
"""Rear tyre F / D [-]."""
N_ROWS = R_FORCE_R + 1



class TyreTable(NamedTuple):
    """Normalised Pacejka curve ``F / D`` over ``z`` (module docstring).

    Attributes:
        dz: grid spacing in z [-].
        force: (n,) F / D at ``z_i = -1 + i dz`` [-].
    """

    dz: float
    force: np.ndarray


def _libm(function, values: np.ndarray) -> np.ndarray:
    """``function`` (a scalar ``math`` function) of each of ``values``."""
    return np.fromiter(map(function, values.tolist()), dtype=np.float64, count=values.size)


def tyre_table(b: float, c: float, e: float, n: int = TYRE_TABLE_SIZE) -> TyreTable:
    """Tabulate eq:GA_model3 for the shape factors B, C, E (independent of mu and F_z)."""
    z = np.linspace(-1.0, 1.0, n)
    inner = np.abs(z) < 1.0
    ba = np.where(inner, z / np.where(inner, 1.0 - np.abs(z), 1.0), 0.0)
    # libm's atan and sin (as in the env's tyre, ga_drive_env.kernels.tire), not numpy's: on an
    # AVX-512 CPU np.arctan takes numpy's own vector code, whose last bits differ from libm's,
    # and this table feeds every prediction (docs/reproducibility.md)
    phi = ba + e * (_libm(math.atan, ba) - ba)
    force = -_libm(math.sin, c * _libm(math.atan, phi))
    # z = +-1 is alpha = +-inf: phi -> +-inf for E < 1 and the force saturates
    force[~inner] = -np.sign(z[~inner]) * math.sin(c * math.pi / 2.0)
    return TyreTable(2.0 / (n - 1), force)


@njit(cache=True, inline="always")
def tyre_cell(alpha, b, dz, n):
    """Coordinate of slip angle ``alpha`` [rad] in a tyre table of ``n`` points spaced ``dz``.

    In [0, n - 1); a NaN slip maps to 0, so the look-up stays inside the table (the rollout's
    finiteness check ends that candidate).
    """
    ba = b * alpha
    u = (ba / (1.0 + abs(ba)) + 1.0) / dz
    return min(u, n - 1.000001) if u >= 0.0 else 0.0


@njit(cache=True, inline="always")
def interpolate(values, u):
    """``values`` linearly interpolated at the fractional index ``u`` in [0, n - 1)."""
    i = int(u)
    return values[i] + (u - i) * (values[i + 1] - values[i])


@njit(cache=True, inline="always")
def lateral_jacobian(vx, c_d, k_f, k_r, inv, p):
    """J = d(V_y', omega') / d(V_y, omega) [1/s] as ``(j11, j12, j21, j22)``.

    Args:
        vx: longitudinal speed [m/s].
        c_d: cos(delta) [-].
        k_f: slope dF/d alpha of the front lateral force [N/rad].
        k_r: the same at the rear [N/rad].
        inv: 1 / (V_x + eps) [s/m]; d alpha_f = (dV_y + l_f d omega) inv, d alpha_r likewise
            with -l_r.
        p: vehicle kernel parameters.
    """
    kf = 2.0 * k_f * c_d * inv
    kr = 2.0 * k_r * inv
    j11 = (kr + kf) / p.m
    j12 = -vx + (kf * p.l_f - kr * p.l_r) / p.m
    j21 = (kf * p.l_f - kr * p.l_r) / p.j
    j22 = (kf * p.l_f * p.l_f + kr * p.l_r * p.l_r) / p.j
    return j11, j12, j21, j22


@njit(cache=True, inline="always")
def fastest_rate(vx, p):
    """Largest |eigenvalue| [1/s] of the (V_y, omega) Jacobian at zero slip and speed ``vx``."""
    k0 = -p.b * p.c * p.mu * p.fz  # dF/d alpha at zero slip
    inv = 1.0 / (vx + p.eps0 * exp_clamped(-vx))
    j11, j12, j21, j22 = lateral_jacobian(vx, 1.0, k0, k0, inv, p)
    half_trace = 0.5 * (j11 + j22)
    det = j11 * j22 - j12 * j21
    disc = half_trace * half_trace - det
    # a real pair, or a complex one with |lambda|^2 = det; both computed, so it vectorises
    real_pair = abs(half_trace) + math.sqrt(max(disc, 0.0))
    return real_pair if disc >= 0.0 else math.sqrt(max(det, 0.0))


@njit(cache=True, inline="always")
def n_substeps(vx, dt, p):
    """RK4 sub-steps of ``dt`` [s] keeping |lambda| h <= RK4_STABLE_STEP, as a float >= 1.

    1 for a NaN speed (that candidate's rollout is ended by its cost check).
    """
    n = math.ceil(dt * fastest_rate(vx, p) / RK4_STABLE_STEP)
    return max(n, 1.0) if n >= 1.0 else 1.0


@njit(cache=True)
def population_work(x0, n):
    """Work array (N_ROWS, n) of ``n`` candidates, all at state ``x0`` (NX,), all active."""
    work = np.zeros((N_ROWS, n))
    for i in range(NX):
        work[R_X + i] = x0[i]
    work[R_NSUB] = 1.0
    return work


@njit(cache=True)
def stop_candidate(work, j):
    """Freeze candidate ``j`` for the rest of the rollout (its state no longer advances)."""
    work[R_NSUB, j] = 0.0
    for i in range(NX):
        work[R_X + i, j] = 0.0  # finite, so its idle arithmetic stays finite


@njit(cache=True, error_model="numpy")  # no ZeroDivisionError check, which stops vectorising
def _rk4_stage(work, a, w, keep, track, p, table):
    """Rates at the stage states; accumulate ``keep * acc + w * k``; next stage ``x + a h k``."""
    n = work.shape[1]
    n_track = track.theta.shape[0]
    n_tyre = table.force.shape[0]
    # vectorised: table coordinates of s and of both slip angles
    for j in range(n):
        vx = work[R_STAGE + IX_VX, j]
        vy = work[R_STAGE + IX_VY, j]
        om = work[R_STAGE + IX_OMEGA, j]
        inv = 1.0 / (vx + p.eps0 * exp_clamped(-vx))  # eq:GA_model4
        work[R_CELL_F, j] = tyre_cell((vy + p.l_f * om) * inv - work[R_STAGE + IX_DELTA, j],
                                      p.b, table.dz, n_tyre)
        work[R_CELL_R, j] = tyre_cell((vy - p.l_r * om) * inv, p.b, table.dz, n_tyre)
        u = wrap_s(work[R_STAGE + IX_S, j], track.length) / track.ds
        work[R_CELL_S, j] = min(u, n_track - 1.000001) if u >= 0.0 else 0.0
    # scalar: the gathers
    for j in range(n):
        work[R_THETA, j] = interpolate(track.theta, work[R_CELL_S, j])
        work[R_KAPPA, j] = interpolate(track.kappa, work[R_CELL_S, j])
        work[R_FORCE_F, j] = interpolate(table.force, work[R_CELL_F, j])
        work[R_FORCE_R, j] = interpolate(table.force, work[R_CELL_R, j])
    # vectorised: eq:GA_model; the body and the actuators in two loops, as one loop storing
    # all eight rates needs more run-time alias checks than LLVM's vectoriser allows
    d = p.mu * p.fz
    for j in range(n):
        s_e, c_e = sincos(work[R_STAGE + IX_PSI, j] - work[R_THETA, j])
        s_d, c_d = sincos(work[R_STAGE + IX_DELTA, j])
        (work[R_K + IX_S, j], work[R_K + IX_Y, j], work[R_K + IX_PSI, j], work[R_K + IX_VX, j],
         work[R_K + IX_VY, j], work[R_K + IX_OMEGA, j]) = body_rates(
            work[R_STAGE + IX_Y, j], work[R_STAGE + IX_VX, j], work[R_STAGE + IX_VY, j],
            work[R_STAGE + IX_OMEGA, j], work[R_STAGE + IX_TAU, j], s_e, c_e, s_d, c_d,
            work[R_KAPPA, j], (d * work[R_FORCE_F, j], d * work[R_FORCE_R, j]), p)
    for j in range(n):
        work[R_K + IX_DELTA, j], work[R_K + IX_TAU, j] = actuator_rates(
            work[R_STAGE + IX_DELTA, j], work[R_STAGE + IX_TAU, j], work[R_U1, j],
            work[R_U2, j], p)
    # vectorised: the RK4 bookkeeping, one state component at a time
    for i in range(NX):
        for j in range(n):
            work[R_ACC + i, j] = keep * work[R_ACC + i, j] + w * work[R_K + i, j]
            work[R_STAGE + i, j] = work[R_X + i, j] + a * work[R_H, j] * work[R_K + i, j]


@njit(cache=True)
def _rk4_pass(work, track, p, table):
    """One RK4 step of ``h = work[R_H]`` for every candidate (``h = 0``: unchanged)."""
    n = work.shape[1]
    for i in range(NX):
        work[R_STAGE + i] = work[R_X + i]
    _rk4_stage(work, 0.5, 1.0, 0.0, track, p, table)
    _rk4_stage(work, 0.5, 2.0, 1.0, track, p, table)
    _rk4_stage(work, 1.0, 2.0, 1.0, track, p, table)
    _rk4_stage(work, 0.0, 1.0, 1.0, track, p, table)
    for j in range(n):
        w = work[R_H, j] / 6.0
        for i in range(NX):
            work[R_X + i, j] += w * work[R_ACC + i, j]
        work[R_X + IX_DELTA, j] = min(max(work[R_X + IX_DELTA, j], -p.delta_max), p.delta_max)
        work[R_X + IX_TAU, j] = min(max(work[R_X + IX_TAU, j], p.tau_min), p.tau_max)


@njit(cache=True, inline="always")
def _copy_candidate(src, j, dst, c):
    """Column ``j`` of work array ``src`` to column ``c`` of ``dst``: state, h, sub-steps, u."""
    for i in range(NX):
        dst[R_X + i, c] = src[R_X + i, j]
    for r in (R_H, R_NSUB, R_U1, R_U2):
        dst[r, c] = src[r, j]


@njit(cache=True)
def _further_substeps(work, track, p, table):
    """Sub-steps 2, 3, ... of the candidates that need them (more than one this model step).

    They are gathered into a work array of their own, which is compacted after each pass as
    candidates finish, so the passes cost what the slow candidates need, not the whole
    population (at rest a step takes 8 sub-steps, from 4 m/s one).
    """
    column = np.flatnonzero(work[R_NSUB] > 1.0)  # candidate of each column of ``few``
    done = 1.0  # sub-steps taken by every candidate in ``few``
    few = np.zeros((N_ROWS, column.shape[0]))
    for c in range(column.shape[0]):
        _copy_candidate(work, column[c], few, c)
    while few.shape[1] > 0:
        _rk4_pass(few, track, p, table)
        done += 1.0
        more = few[R_NSUB] > done
        for c in np.flatnonzero(~more):
            _copy_candidate(few, c, work, column[c])
        column = column[more]
        rest = np.zeros((N_ROWS, column.shape[0]))
        for c, kept in enumerate(np.flatnonzero(more)):
            _copy_candidate(few, kept, rest, c)
        few = rest


@njit(cache=True, error_model="numpy")  # no ZeroDivisionError check, which stops vectorising
def advance(work, dt, n_steps, track, p, table):
    """Advance every candidate by ``n_steps`` model steps of ``dt`` [s].

    The inputs held are the rows R_U1, R_U2; each model step is split into
    :func:`n_substeps` RK4 steps for each candidate's own speed at its start. A stopped
    candidate (0 sub-steps, :func:`stop_candidate`) stays where it is.

    Args:
        work: (N_ROWS, P) population work array (:func:`population_work`).
        dt: model step [s].
        n_steps: model steps.
        track: :class:`ga_drive_env.kernels.chs.TrackTable`.
        p: vehicle kernel parameters.
        table: :class:`TyreTable` of ``p``'s B, C, E.
    """
    n = work.shape[1]
    for _ in range(n_steps):
        for j in range(n):  # vectorised
            active = work[R_NSUB, j] > 0.0
            m = n_substeps(work[R_X + IX_VX, j], dt, p) if active else 0.0
            work[R_NSUB, j] = m
            work[R_H, j] = dt / m if active else 0.0
        most = 0.0
        for j in range(n):  # apart, as a max reduction does not vectorise
            most = max(most, work[R_NSUB, j])
        _rk4_pass(work, track, p, table)
        if most > 1.0:
            _further_substeps(work, track, p, table)


@njit(cache=True)
def rollout(x0, inputs, dt, n_sub, track, p, table, states):
    """States (N + 1, NX) at the interval boundaries under held inputs (N, NU), as planned.

    A population of one: the trajectory each candidate of a lockstep rollout follows.
    """
    work = population_work(x0, 1)
    states[0] = x0
    for k in range(inputs.shape[0]):
        work[R_U1, 0] = inputs[k, IU_DDELTA]
        work[R_U2, 0] = inputs[k, IU_DTAU]
        advance(work, dt, n_sub, track, p, table)
        for i in range(NX):
            states[k + 1, i] = work[R_X + i, 0]
