"""Stage, terminal and trajectory cost of the paper (eq:GA_cost1..eq:GA_cost6).

| symbol   | meaning                                                | unit     | paper label  |
|----------|--------------------------------------------------------|----------|--------------|
| x, u     | state (layout of ga_drive_env.state), input rates      | SI       | eq:GA_model2 |
| L_state  | w2 y^2 + w4 (Vx-v_ref)^2 + w5 Vy^2 + w6 om^2 + w7 d^2 + w8 tau^2 | 1/s | eq:GA_cost2 |
| L_U      | s1 u1^2 + s2 u2^2                                      | 1/s      | eq:GA_cost3  |
| Z_1..Z_10| slacks y-b_yl, b_yh-y, delta.., tau.., u1.., u2..      | SI       | eq:GA_const2 |
| b_yl, b_yh | lateral bounds at s, nominal moved with the road edges | m   | eq:GA_const2 |
| L_cnstr  | sum_i exp(1 - p_i Z_i), without L_Obs                  | 1/s      | eq:GA_cost4  |
| Z_obs    | max(gap, 0), gap = approximate ellipse-ellipse distance | m       | eq:GA_const2 |
| L_Obs    | sum_i p_obs / (Z_obs_i + eps_obs)                      | 1/s      | eq:GA_cost5  |
| L_N      | 1/2 L_state_N dt + L_cnstr_N dt                        | -        | eq:GA_cost6  |
| L_tot    | L_N + sum_k (L_state/2 + L_U/2 + L_cnstr + L_Obs) dt   | -        | eq:GA_cost1  |

Choices where the paper is silent, each written where it acts:

* ``Z_obs = max(gap, 0)``. The five-line gap is negative when the ellipses overlap; fed to
  ``p / (Z + eps)`` unclamped it would make the penalty explode at ``gap = -eps`` and turn
  negative (a reward) for deeper overlaps. Clamped, every overlap costs the contact value
  ``p / eps``, the largest the paper's formula gives.
* ``L_cnstr_N`` has only the state and obstacle terms: there is no input at step N.
* An exponent above ``EXP_CAP`` continues linearly (value and slope match at the cap), so a
  wild rollout gets a huge but finite, still ordered cost instead of ``inf``.
* Obstacle gaps are taken in the curvilinear (s, y) plane as the paper does (fig:OBS): the ego
  ellipse at ``(0, y)`` with heading ``psi - theta_c(s)``, each obstacle at
  ``(wrap(s_obs - s), y_obs)`` with its road-relative heading, the ``s`` difference wrapped to
  (-L/2, L/2] because the ego's ``s`` grows lap after lap while obstacles' stay in [0, L).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ga_drive_env.kernels.chs import heading_curvature, width_offsets, wrap_ds
from ga_drive_env.kernels.ellipse import ellipse_gap_approx
from ga_drive_env.kernels.fastmath import exp_clamped
from ga_drive_env.kernels.obstacles import IO_A, IO_B, IO_S, IO_THETA, IO_Y, propagate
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

EXP_CAP = 50.0
"""Exponent above which the soft-constraint exponential continues linearly [-]."""


@njit(cache=True, inline="always")
def soft_exp(arg):
    """``exp(arg)`` up to ``EXP_CAP``, then its tangent line there (finite for any ``arg``).

    A polynomial exponential (:func:`ga_drive_env.kernels.fastmath.exp_clamped`, relative error
    below 3e-14), so the planners' loops over candidates vectorise; below ``-EXP_LIMIT`` it
    stays at ``exp(-EXP_LIMIT)`` (2e-22), a slack of more than 50 / p_i.
    """
    e = exp_clamped(min(arg, EXP_CAP))
    return e if arg <= EXP_CAP else e * (1.0 + (arg - EXP_CAP))


@njit(cache=True, inline="always")
def state_terms(y, vx, vy, omega, delta, tau, v_ref, c):
    """L_state of eq:GA_cost2 [1/s] from the state's components (SI) and v_ref [m/s]."""
    dv = vx - v_ref
    return (c.w2 * y * y + c.w4 * dv * dv + c.w5 * vy * vy + c.w6 * omega * omega
            + c.w7 * delta * delta + c.w8 * tau * tau)


@njit(cache=True, inline="always")
def input_terms(u1, u2, c):
    """L_U of eq:GA_cost3 [1/s] for the input rates [rad/s, N m/s]."""
    return c.s1 * u1 * u1 + c.s2 * u2 * u2


@njit(cache=True, inline="always")
def lateral_bounds(track, s, c):
    """The road's bounds ``(b_yl(s), b_yh(s))`` at abscissa ``s`` [m] (docs/design.md §2.4).

    ``c.b_yl - dw_right(s)`` and ``c.b_yh + dw_left(s)``: the nominal bounds moved with the
    road's edges, so the margin between bound and edge stays; exactly ``c.b_yl, c.b_yh``
    on a road of constant width.
    """
    dw_left, dw_right = width_offsets(track, s)
    return c.b_yl - dw_right, c.b_yh + dw_left


@njit(cache=True, inline="always")
def state_constraint_terms(y, delta, tau, c):
    """Terms Z_1..Z_6 of eq:GA_cost4 with the nominal bounds ``c.b_yl``, ``c.b_yh`` [1/s]."""
    return state_constraint_terms_at(y, delta, tau, c.b_yl, c.b_yh, c)


@njit(cache=True, inline="always")
def state_constraint_terms_at(y, delta, tau, b_yl, b_yh, c):
    """Terms Z_1..Z_6 of eq:GA_cost4 (y, delta, tau slacks of eq:GA_const2) [1/s].

    ``b_yl``, ``b_yh``: the lateral bounds where the state is [m] (:func:`lateral_bounds`).
    """
    return (soft_exp(1.0 - c.p_yl * (y - b_yl)) + soft_exp(1.0 - c.p_yh * (b_yh - y))
            + soft_exp(1.0 - c.p_delta * (delta - c.delta_min))
            + soft_exp(1.0 - c.p_delta * (c.delta_max - delta))
            + soft_exp(1.0 - c.p_tau * (tau - c.tau_min))
            + soft_exp(1.0 - c.p_tau * (c.tau_max - tau)))


@njit(cache=True, inline="always")
def input_constraint_terms(u1, u2, c):
    """Terms Z_7..Z_10 of eq:GA_cost4 (input-rate slacks of eq:GA_const2) [1/s]."""
    return (soft_exp(1.0 - c.p_u1 * (u1 - c.ddelta_min))
            + soft_exp(1.0 - c.p_u1 * (c.ddelta_max - u1))
            + soft_exp(1.0 - c.p_u2 * (u2 - c.dtau_min))
            + soft_exp(1.0 - c.p_u2 * (c.dtau_max - u2)))


@njit(cache=True)
def state_cost(x, v_ref, c):
    """L_state of eq:GA_cost2 [1/s] for state ``x`` (NX,) and reference speed ``v_ref`` [m/s]."""
    return state_terms(x[IX_Y], x[IX_VX], x[IX_VY], x[IX_OMEGA], x[IX_DELTA], x[IX_TAU], v_ref,
                       c)


@njit(cache=True)
def input_cost(u, c):
    """L_U of eq:GA_cost3 [1/s] for input rates ``u`` (NU,) [rad/s, N m/s]."""
    return input_terms(u[IU_DDELTA], u[IU_DTAU], c)


@njit(cache=True)
def state_constraint_cost(x, c):
    """Terms Z_1..Z_6 of eq:GA_cost4 [1/s] for state ``x`` (NX,)."""
    return state_constraint_terms(x[IX_Y], x[IX_DELTA], x[IX_TAU], c)


@njit(cache=True)
def input_constraint_cost(u, c):
    """Terms Z_7..Z_10 of eq:GA_cost4 [1/s] for input rates ``u`` (NU,)."""
    return input_constraint_terms(u[IU_DDELTA], u[IU_DTAU], c)


@njit(cache=True)
def obstacle_cost(gaps, c):
    """L_Obs of eq:GA_cost5 [1/s] for gaps (K,) [m], with Z_obs = max(gap, 0) (see module)."""
    total = 0.0
    for i in range(gaps.shape[0]):
        total += c.p_obs / (max(gaps[i], 0.0) + c.eps_obs)
    return total


@njit(cache=True)
def ego_gaps(x, obstacles, track, c, gaps):
    """Approximate gaps between the ego ellipse at ``x`` and each obstacle (fig:OBS).

    Args:
        x: (NX,) ego state; ``s`` may exceed the lap length.
        obstacles: (K, NO) obstacles at the same instant, layout of
            :mod:`ga_drive_env.obstacles`.
        track: :class:`ga_drive_env.kernels.chs.TrackTable` (its ``length`` and heading).
        c: :class:`ga_drive_env.cost.CostKernelParams` (ego semi-axes).
        gaps: (K,) written with the five-line gap [m], negative when overlapping.
    """
    if obstacles.shape[0] == 0:
        return
    theta_c, _ = heading_curvature(track, x[IX_S])
    th_ego = x[IX_PSI] - theta_c
    for i in range(obstacles.shape[0]):
        ds = wrap_ds(obstacles[i, IO_S] - x[IX_S], track.length)
        gaps[i] = ellipse_gap_approx(0.0, x[IX_Y], th_ego, c.ego_a, c.ego_b,
                                     ds, obstacles[i, IO_Y], obstacles[i, IO_THETA],
                                     obstacles[i, IO_A], obstacles[i, IO_B])


@njit(cache=True, inline="always")
def stage_sum(l_state, l_input, l_cnstr_state, l_cnstr_input, l_obs, dt):
    """One summand of eq:GA_cost1, ``(L_state / 2 + L_U / 2 + L_cnstr + L_Obs) dt`` [-].

    The only place the stage terms are weighted and added; eq:GA_cost6's terminal summand is
    this with no input terms (``l_input = l_cnstr_input = 0``).

    Args:
        l_state: L_state, eq:GA_cost2 [1/s].
        l_input: L_U, eq:GA_cost3 [1/s].
        l_cnstr_state: terms Z_1..Z_6 of eq:GA_cost4 [1/s].
        l_cnstr_input: terms Z_7..Z_10 of eq:GA_cost4 [1/s].
        l_obs: L_Obs, eq:GA_cost5 [1/s].
        dt: step length [s].
    """
    return (0.5 * l_state + 0.5 * l_input + l_cnstr_state + l_cnstr_input + l_obs) * dt


@njit(cache=True)
def stage_cost(x, u, v_ref, gaps, c, dt):
    """Stage cost of one step of length ``dt`` [s] at state ``x`` (NX,) and input ``u`` (NU,).

    ``gaps`` (K,) are the ego-obstacle gaps at that step [m] (see :func:`ego_gaps`); returns
    eq:GA_cost1's summand [-].
    """
    return stage_sum(state_cost(x, v_ref, c), input_cost(u, c), state_constraint_cost(x, c),
                     input_constraint_cost(u, c), obstacle_cost(gaps, c), dt)


@njit(cache=True)
def road_stage_cost(x, u, v_ref, gaps, track, c, dt):
    """:func:`stage_cost` with the lateral bounds of the road at ``x``'s abscissa.

    ``track`` is the table; on a road of constant width this is :func:`stage_cost` bit for
    bit.
    """
    b_yl, b_yh = lateral_bounds(track, x[IX_S], c)
    return stage_sum(state_cost(x, v_ref, c), input_cost(u, c),
                     state_constraint_terms_at(x[IX_Y], x[IX_DELTA], x[IX_TAU], b_yl, b_yh, c),
                     input_constraint_cost(u, c), obstacle_cost(gaps, c), dt)


@njit(cache=True)
def road_terminal_cost(x, v_ref, gaps, track, c):
    """:func:`terminal_cost` with the lateral bounds of the road at ``x``'s abscissa."""
    b_yl, b_yh = lateral_bounds(track, x[IX_S], c)
    return stage_sum(state_cost(x, v_ref, c), 0.0,
                     state_constraint_terms_at(x[IX_Y], x[IX_DELTA], x[IX_TAU], b_yl, b_yh, c),
                     0.0, obstacle_cost(gaps, c), c.dt)


@njit(cache=True)
def terminal_cost(x, v_ref, gaps, c):
    """L_N of eq:GA_cost6 [-]: (L_state_N / 2 + state and obstacle penalties at N) dt."""
    return stage_sum(state_cost(x, v_ref, c), 0.0, state_constraint_cost(x, c), 0.0,
                     obstacle_cost(gaps, c), c.dt)


@njit(cache=True)
def predict_obstacles(obstacles, n_steps, dt, length, out):
    """Constant-velocity obstacle prediction at ``k dt``, k = 0..n_steps (paper §III-D).

    Args:
        obstacles: (K, NO) latest measurement.
        n_steps: horizon length N.
        dt: horizon step [s].
        length: lap length [m].
        out: (N + 1, K, NO) written with the obstacles at each step.
    """
    for k in range(n_steps + 1):
        propagate(obstacles, k * dt, length, out[k])


@njit(cache=True)
def trajectory_cost(states, inputs, v_ref, predictions, track, c):
    """L_tot of eq:GA_cost1 for a whole trajectory [-].

    Args:
        states: (N + 1, NX) x_0..x_N.
        inputs: (N, NU) u_0..u_{N-1} [rad/s, N m/s].
        v_ref: reference speed [m/s].
        predictions: (N + 1, K, NO) obstacles at each step (:func:`predict_obstacles`).
        track: track table (heading, and the lateral bounds along s).
        c: cost kernel parameters.

    Returns:
        ``L_N + sum_k (L_state_k / 2 + L_U_k / 2 + L_cnstr_k + L_Obs_k) dt``.
    """
    n = inputs.shape[0]
    gaps = np.empty(predictions.shape[1])
    total = 0.0
    for k in range(n):
        ego_gaps(states[k], predictions[k], track, c, gaps)
        total += road_stage_cost(states[k], inputs[k], v_ref, gaps, track, c, c.dt)
    ego_gaps(states[n], predictions[n], track, c, gaps)
    return total + road_terminal_cost(states[n], v_ref, gaps, track, c)
