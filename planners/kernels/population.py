"""L_tot of a whole population of candidate inputs, rolled out in lockstep (GA-MPC and MPPI).

Both sampling planners score their candidates here: the planner model
(:mod:`planners.kernels.planner_model`) advances every candidate one RK4 stage at a time over
a ``(rows, P)`` work array, and eq:GA_cost1 is summed per candidate with the same kernels as
:func:`ga_drive_env.kernels.cost.trajectory_cost`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ga_drive_env.kernels.chs import wrap_s
from ga_drive_env.kernels.cost import (
    ego_gaps,
    input_constraint_terms,
    input_terms,
    obstacle_cost,
    stage_sum,
    state_constraint_terms_at,
    state_terms,
)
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
from planners.kernels.planner_model import (
    R_NSUB,
    R_U1,
    R_U2,
    R_X,
    advance,
    interpolate,
    population_work,
    stop_candidate,
)

LOCKSTEP_CHUNK = 32
"""Candidates per lockstep chunk at most: 50 candidates make two chunks, one per core [-].

Timings behind the chunking are in docs/tuning.md §4.3.
"""


@njit(cache=True)
def _obstacle_costs(work, obstacles, track, cp, x, gaps, out):
    """L_Obs (eq:GA_cost5) of every candidate against ``obstacles`` (K, NO) into ``out``.

    A scalar loop (the gap needs a table look-up and branches), skipped without obstacles.
    """
    if obstacles.shape[0] == 0:
        return
    for j in range(work.shape[1]):
        for i in range(NX):
            x[i] = work[R_X + i, j]
        ego_gaps(x, obstacles, track, cp, gaps)
        out[j] = obstacle_cost(gaps, cp)


@njit(cache=True, error_model="numpy")
def _lateral_bounds(work, track, cp, cell, low, high):
    """The road's bounds b_yl(s), b_yh(s) at every candidate's abscissa into ``low``, ``high``.

    Run only on a road whose width varies (on a constant one the bounds are the scalars
    ``cp.b_yl``, ``cp.b_yh``): the table cells in a vectorised loop, as the model's
    (:func:`planners.kernels.planner_model.interpolate`), then the gathers, two per side,
    in a scalar one; the table's ``dw_left``, ``dw_right`` are then sampled like ``theta``.
    """
    last = track.theta.shape[0] - 1.000001
    for j in range(work.shape[1]):  # vectorised
        u = wrap_s(work[R_X + IX_S, j], track.length) / track.ds
        cell[j] = min(u, last) if u >= 0.0 else 0.0
    for j in range(work.shape[1]):  # the gathers
        low[j] = cp.b_yl - interpolate(track.dw_right, cell[j])
        high[j] = cp.b_yh + interpolate(track.dw_left, cell[j])


@njit(cache=True, error_model="numpy")  # no ZeroDivisionError check, which stops vectorising
def population_cost(x0, inputs, v_ref, predictions, model_dt, n_sub, track, vp, tyre, cp,
                    costs):
    """L_tot (eq:GA_cost1) of each candidate, all rolled out together in lockstep.

    The model integrates each input clipped to the rate bounds, as the plant would apply it;
    the cost weighs the candidate's raw input, so eq:GA_cost3/4 still see out-of-bound values.
    A candidate whose cost or state stops being finite is stopped there with cost ``inf``.
    Same terms as :func:`ga_drive_env.kernels.cost.trajectory_cost`, over rows of candidates.

    Args:
        x0: (NX,) initial state.
        inputs: (P, N, NU) raw candidate inputs [rad/s, N m/s].
        v_ref: reference speed [m/s].
        predictions: (N + 1, K, NO) obstacles at each step.
        model_dt: model step [s].
        n_sub: model steps per horizon step.
        track: track table (heading, curvature, and the lateral bounds along s).
        vp: vehicle kernel parameters.
        tyre: :class:`planners.kernels.planner_model.TyreTable` of ``vp``.
        cp: cost kernel parameters.
        costs: (P,) written with L_tot (``inf`` where not finite).
    """
    n_cand, n_steps = inputs.shape[0], inputs.shape[1]
    work = population_work(x0, n_cand)
    raw = np.empty((NU, n_cand))  # this step's raw inputs, one row per input
    l_obs = np.zeros(n_cand)
    step = np.empty(n_cand)
    costs[:] = 0.0
    x = np.empty(NX)
    gaps = np.empty(predictions.shape[1])
    low = np.full(n_cand, cp.b_yl)  # lateral bounds at each candidate's s
    high = np.full(n_cand, cp.b_yh)
    cell = np.empty(n_cand)
    varying_width = track.dw_left.shape[0] > 1 or track.dw_right.shape[0] > 1
    for k in range(n_steps + 1):
        _obstacle_costs(work, predictions[k], track, cp, x, gaps, l_obs)
        if varying_width:
            _lateral_bounds(work, track, cp, cell, low, high)
        last = k == n_steps
        for j in range(n_cand):
            raw[IU_DDELTA, j] = inputs[j, min(k, n_steps - 1), IU_DDELTA]
            raw[IU_DTAU, j] = inputs[j, min(k, n_steps - 1), IU_DTAU]
        for j in range(n_cand):  # vectorised: the stage (or terminal) cost alone
            y = work[R_X + IX_Y, j]
            delta = work[R_X + IX_DELTA, j]
            tau = work[R_X + IX_TAU, j]
            u1 = raw[IU_DDELTA, j]
            u2 = raw[IU_DTAU, j]
            l_state = state_terms(y, work[R_X + IX_VX, j], work[R_X + IX_VY, j],
                                  work[R_X + IX_OMEGA, j], delta, tau, v_ref, cp)
            l_cnstr = state_constraint_terms_at(y, delta, tau, low[j], high[j], cp)
            if last:  # eq:GA_cost6: no input at step N
                step[j] = stage_sum(l_state, 0.0, l_cnstr, 0.0, l_obs[j], cp.dt)
            else:  # eq:GA_cost1
                step[j] = stage_sum(l_state, input_terms(u1, u2, cp), l_cnstr,
                                    input_constraint_terms(u1, u2, cp), l_obs[j], cp.dt)
        for j in range(n_cand):
            total = costs[j] + step[j]
            alive = (math.isfinite(total) and math.isfinite(work[R_X + IX_S, j])
                     and math.isfinite(work[R_X + IX_PSI, j]))
            costs[j] = total if alive else math.inf
            work[R_NSUB, j] = work[R_NSUB, j] if alive else 0.0  # a diverged rollout stops
            work[R_U1, j] = min(max(raw[IU_DDELTA, j], cp.ddelta_min), cp.ddelta_max)
            work[R_U2, j] = min(max(raw[IU_DTAU, j], cp.dtau_min), cp.dtau_max)
        for j in range(n_cand):
            if work[R_NSUB, j] == 0.0:
                stop_candidate(work, j)
        if not last:
            advance(work, model_dt, n_sub, track, vp, tyre)


@njit(cache=True, parallel=True)
def evaluate_population(x0, inputs, first, v_ref, predictions, model_dt, n_sub, track, vp, tyre,
                        cp, costs):
    """L_tot of candidates ``first..P-1`` in lockstep chunks run in parallel, no random draws.

    A candidate's cost does not depend on the chunk it is in, so plans are identical for any
    thread count.

    Args:
        x0: (NX,) initial state.
        inputs: (P, N, NU) raw inputs of each candidate [rad/s, N m/s].
        first: first candidate to evaluate (earlier rows keep their ``costs``).
        v_ref: reference speed [m/s].
        predictions: (N + 1, K, NO) obstacle predictions.
        model_dt: model step [s].
        n_sub: model steps per horizon step.
        track: track table.
        vp: vehicle kernel parameters.
        tyre: tyre table of ``vp``.
        cp: cost kernel parameters.
        costs: (P,) written with L_tot (``inf`` where not finite).
    """
    n_eval = inputs.shape[0] - first
    n_chunks = max(-(-n_eval // LOCKSTEP_CHUNK), 1)
    # chunk c takes candidates first + c, first + c + n_chunks, ...: the slow ones (the GA's
    # random candidates, which often brake to rest) are the last rows, so contiguous chunks
    # would load one thread more (timings in docs/tuning.md §4.3)
    for c in prange(n_chunks):
        population_cost(x0, inputs[first + c::n_chunks], v_ref, predictions, model_dt, n_sub,
                        track, vp, tyre, cp, costs[first + c::n_chunks])
