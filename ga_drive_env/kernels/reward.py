"""The env's reward as a kernel: named, bounded terms of one control period.

Two reward modes (``EnvConfig.reward``), both written into the same term layout:

* ``REWARD_SHAPED`` (default, for RL): every term is bounded per step, so no single step can
  dominate a return and a value function can be learnt. With ``v = max(v_ref, V_FLOOR)``,
  ``b`` the lateral bound on the ego's side (b_yh for y >= 0, -b_yl below) and ``g`` the
  smallest accurate obstacle gap, ``r = y / b`` and ``e0`` the edge start:

  | term     | value per step                                       | range             |
  |----------|------------------------------------------------------|-------------------|
  | progress | w_progress clip(ds / (v dt), -1, 1)                  | [-w, w]           |
  | speed    | -w_speed min(((V_x - v_ref) / v)^2, 1)               | [-w, 0]           |
  | lateral  | -w_lateral min(r^2, 1) - w_edge clip((r-e0)/(1-e0), 0, 1)^2 | [-w_l - w_e, 0] |
  | obstacle | -w_obstacle clip(1 - g / d_obstacle, 0, 1)^2         | [-w, 0]           |
  | comfort  | -w_comfort ((u_1 / u_1max)^2 + (u_2 / u_2max)^2) / 2 | [-w, 0]           |
  | cost     | 0                                                    | 0                 |
  | terminal | -w_terminal on collision, off road or loss of control | {-w, 0}           |

* ``REWARD_PAPER_COST``: ``paper_progress ds - paper_cost_scale L dt`` with L the paper's stage
  cost (eq:GA_cost1's summand with GA-MPC's weights) and the same terminal term; the other
  terms are 0. Its soft-constraint exponentials make single steps unbounded (e^9 near a
  bound), which is what the paper's optimiser wants and what PPO cannot learn from.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from numba import njit

from ga_drive_env.state import IU_DDELTA, IU_DTAU, IX_VX, IX_Y

IR_PROGRESS, IR_SPEED, IR_LATERAL, IR_OBSTACLE, IR_COMFORT, IR_COST, IR_TERMINAL = range(7)
"""Indices of the reward terms."""
NR = 7
"""Number of reward terms."""
REWARD_TERM_NAMES = ("progress", "speed", "lateral", "obstacle", "comfort", "cost", "terminal")
"""Names of the terms, in index order (the keys of ``info["reward_terms"]``)."""
REWARD_SHAPED, REWARD_PAPER_COST = 0, 1
"""Kernel codes of the reward modes "shaped" and "paper_cost"."""
V_FLOOR = 1.0
"""Smallest speed that normalises progress and speed error [m/s] (v_ref may be 0)."""


class RewardKernelParams(NamedTuple):
    """Reward weights and scales for kernels (see :class:`ga_drive_env.reward.RewardWeights`)."""

    mode: int
    progress: float
    speed: float
    lateral: float
    edge: float
    edge_start: float
    obstacle: float
    obstacle_distance: float
    comfort: float
    terminal: float
    paper_progress: float
    paper_cost_scale: float
    bound_low: float
    bound_high: float
    ddelta_max: float
    dtau_max: float


@njit(cache=True)
def reward_terms(r, ds, x, u, v_ref, period, min_gap, step_cost, terminated, out):
    """:func:`reward_terms_at` on a road of constant width (the nominal bounds of ``r``)."""
    return reward_terms_at(r, ds, x, u, v_ref, period, min_gap, step_cost, terminated, out,
                           0.0, 0.0)


@njit(cache=True)
def reward_terms_at(r, ds, x, u, v_ref, period, min_gap, step_cost, terminated, out, dw_left,
                    dw_right):
    """Write the terms of one control period into ``out`` (NR,) and return their sum.

    Args:
        r: :class:`RewardKernelParams`.
        ds: progress along the centreline over the period [m].
        x: (NX,) plant state at the end of the period.
        u: (NU,) input rates applied [rad/s, N m/s].
        v_ref: reference speed [m/s].
        period: control period [s].
        min_gap: smallest accurate ego-obstacle gap at the end, inf without obstacles [m].
        step_cost: the paper's stage cost of the period times the period [-].
        terminated: whether the period ended in a collision, off road or loss of control.
        out: (NR,) written with the terms, layout ``IR_*``.
        dw_left: widening of the road on the left at the end state's s [m]: the bound b on
            that side is ``r.bound_high + dw_left`` (0 for a road of constant width).
        dw_right: widening on the right: ``b = r.bound_low - dw_right`` there [m].
    """
    for i in range(NR):
        out[i] = 0.0
    if r.mode == REWARD_PAPER_COST:
        out[IR_PROGRESS] = r.paper_progress * ds
        out[IR_COST] = -r.paper_cost_scale * step_cost
    else:
        v = max(v_ref, V_FLOOR)
        out[IR_PROGRESS] = r.progress * min(max(ds / (v * period), -1.0), 1.0)
        dv = (x[IX_VX] - v_ref) / v
        out[IR_SPEED] = -r.speed * min(dv * dv, 1.0)
        y = x[IX_Y]
        rel = y / (r.bound_high + dw_left) if y >= 0.0 else y / (r.bound_low - dw_right)
        edge = min(max((rel - r.edge_start) / (1.0 - r.edge_start), 0.0), 1.0)
        out[IR_LATERAL] = -r.lateral * min(rel * rel, 1.0) - r.edge * edge * edge
        if math.isfinite(min_gap):
            near = min(max(1.0 - min_gap / r.obstacle_distance, 0.0), 1.0)
            out[IR_OBSTACLE] = -r.obstacle * near * near
        c1 = u[IU_DDELTA] / r.ddelta_max
        c2 = u[IU_DTAU] / r.dtau_max
        out[IR_COMFORT] = -r.comfort * 0.5 * (c1 * c1 + c2 * c2)
    if terminated:
        out[IR_TERMINAL] = -r.terminal
    total = 0.0
    for i in range(NR):
        total += out[i]
    return total
