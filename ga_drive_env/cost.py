"""Weights of the paper's cost function (eq:GA_cost1..eq:GA_cost6) and their kernel form.

The cost lives in ``ga_drive_env`` rather than in ``planners`` because three users share one
stage cost: the GA-MPC planner, the env's reward and the evaluation's closed-loop cost.
:class:`CostWeights` holds the tunable numbers; :func:`cost_params` joins them with the bounds
they act on (lateral road bounds from the track, actuator and rate bounds from the vehicle) into
a :class:`CostKernelParams` NamedTuple that the njit kernels of
:mod:`ga_drive_env.kernels.cost` accept.

Units. ``L_tot`` is dimensionless; each stage term is a cost *rate* [1/s], multiplied by the
horizon step ``dt`` [s] in eq:GA_cost1. A quadratic weight on a quantity ``q`` of unit ``U``
therefore has unit ``1/(U^2 s)``; an exponential slope ``p`` multiplies a slack of unit ``U`` so
has unit ``1/U`` (the exponential itself is a rate in [1/s] with an implicit unit factor).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import NamedTuple

from ga_drive_env.vehicle import VehicleParams


class CostKernelParams(NamedTuple):
    """Flat, numba-friendly weights and bounds for :mod:`ga_drive_env.kernels.cost` (SI)."""

    w2: float
    w4: float
    w5: float
    w6: float
    w7: float
    w8: float
    s1: float
    s2: float
    p_yl: float
    p_yh: float
    p_delta: float
    p_tau: float
    p_u1: float
    p_u2: float
    p_obs: float
    eps_obs: float
    dt: float
    b_yl: float
    b_yh: float
    delta_min: float
    delta_max: float
    tau_min: float
    tau_max: float
    ddelta_min: float
    ddelta_max: float
    dtau_min: float
    dtau_max: float
    ego_a: float
    ego_b: float


@dataclass(frozen=True)
class CostWeights:
    """Weights W, S, P of eq:GA_cost2..eq:GA_cost5 (the horizon step is the planner's).

    The paper publishes no weights. These were tuned once, in closed loop with GA-MPC on the
    urban lap, and are used unchanged for every scenario, as the paper does. The exponential
    penalties of eq:GA_cost4 are worth e at their bound whatever the slope, so the tracking,
    comfort and obstacle weights are small enough to keep those terms well below e for
    ordinary errors (otherwise the planner trades a bound for speed); ``w6`` (yaw rate) is
    what slows the car into curves, and ``p_obs = w2 / 2``. The cost is described in
    docs/design.md §7; the trials behind each value, with their numbers, are in
    docs/tuning.md §1.
    """

    w2: float = 0.3
    """Lateral offset y^2 weight [1/(m^2 s)] (eq:GA_cost2)."""
    w4: float = 0.03
    """Speed error (V_x - V_x_ref)^2 weight [s/m^2] (eq:GA_cost2)."""
    w5: float = 0.3
    """Lateral body speed V_y^2 weight [s/m^2] (eq:GA_cost2)."""
    w6: float = 1.2
    """Yaw rate omega^2 weight [s/rad^2] (eq:GA_cost2)."""
    w7: float = 0.03
    """Steering angle delta^2 weight [1/(rad^2 s)] (eq:GA_cost2)."""
    w8: float = 3.0e-8
    """Wheel torque tau^2 weight [1/(N^2 m^2 s)] (eq:GA_cost2)."""
    s1: float = 0.009
    """Steering rate u_1^2 weight [s/rad^2] (eq:GA_cost3)."""
    s2: float = 3.0e-10
    """Torque rate u_2^2 weight [s/(N^2 m^2)] (eq:GA_cost3)."""
    p_yl: float = 8.0
    """Slope of exp(1 - p Z_1) on Z_1 = y - b_yl [1/m] (eq:GA_cost4)."""
    p_yh: float = 8.0
    """Slope of exp(1 - p Z_2) on Z_2 = b_yh - y [1/m] (eq:GA_cost4)."""
    p_delta: float = 20.0
    """Slope on both steering slacks Z_3, Z_4 [1/rad] (eq:GA_cost4)."""
    p_tau: float = 0.02
    """Slope on both torque slacks Z_5, Z_6 [1/(N m)] (eq:GA_cost4)."""
    p_u1: float = 15.0
    """Slope on both steering-rate slacks Z_7, Z_8 [s/rad] (eq:GA_cost4)."""
    p_u2: float = 0.003
    """Slope on both torque-rate slacks Z_9, Z_10 [s/(N m)] (eq:GA_cost4)."""
    p_obs: float = 0.15
    """Numerator of the obstacle penalty p_obs / (Z_obs + eps_obs) [m/s] (eq:GA_cost5)."""
    eps_obs: float = 0.05
    """Regulariser of the obstacle penalty at zero gap [m] (eq:GA_cost5)."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"CostWeights.{f.name} must be a finite number, got {value!r}")
            if f.name == "eps_obs" and value <= 0:
                raise ValueError(f"CostWeights.{f.name} must be > 0, got {value}")
            if value < 0:
                raise ValueError(f"CostWeights.{f.name} must be >= 0, got {value}")

    def kernel(self, vehicle: VehicleParams, track_bounds: tuple[float, float],
               dt: float = math.nan) -> CostKernelParams:
        """The weights and their bounds as a kernel NamedTuple (cached), :func:`cost_params`."""
        return cost_params(self, vehicle, track_bounds, dt)


@lru_cache(maxsize=64)
def cost_params(weights: CostWeights, vehicle: VehicleParams,
                track_bounds: tuple[float, float], dt: float = math.nan) -> CostKernelParams:
    """Join weights and bounds into the NamedTuple the cost kernels take (built once per key).

    Args:
        weights: the cost weights.
        vehicle: nominal vehicle; gives the delta, tau and input-rate bounds (eq:GA_const1) and
            the ego ellipse's semi-axes.
        track_bounds: ``(b_yl, b_yh)`` lateral bounds of the CoG [m], ``b_yl < b_yh``.
        dt: horizon step of the sums in eq:GA_cost1 and eq:GA_cost6 [s], the planner's
            (:class:`planners.horizon.HorizonConfig`'s ``dt``, its one home). NaN for users
            that score single steps with their own period (the env): a whole trajectory
            scored without a horizon is then NaN, not a number at a made-up step.

    Returns:
        The kernel parameters.

    Raises:
        ValueError: if the bounds are not finite or inverted, or ``dt`` is neither > 0 nor NaN.
    """
    b_yl, b_yh = (float(b) for b in track_bounds)
    if not (math.isfinite(b_yl) and math.isfinite(b_yh)) or b_yl >= b_yh:
        raise ValueError(f"cost_params track_bounds must be finite with b_yl < b_yh, "
                         f"got {track_bounds!r}")
    if not (dt > 0 or math.isnan(dt)):
        raise ValueError(f"cost_params dt must be > 0 (or NaN: no horizon), got {dt!r}")
    return CostKernelParams(
        w2=weights.w2, w4=weights.w4, w5=weights.w5, w6=weights.w6, w7=weights.w7,
        w8=weights.w8, s1=weights.s1, s2=weights.s2,
        p_yl=weights.p_yl, p_yh=weights.p_yh, p_delta=weights.p_delta, p_tau=weights.p_tau,
        p_u1=weights.p_u1, p_u2=weights.p_u2, p_obs=weights.p_obs, eps_obs=weights.eps_obs,
        dt=float(dt), b_yl=b_yl, b_yh=b_yh,
        delta_min=-vehicle.delta_max, delta_max=vehicle.delta_max,
        tau_min=vehicle.tau_min, tau_max=vehicle.tau_max,
        ddelta_min=-vehicle.ddelta_max, ddelta_max=vehicle.ddelta_max,
        dtau_min=-vehicle.dtau_max, dtau_max=vehicle.dtau_max,
        ego_a=float(vehicle.semi_axes[0]), ego_b=float(vehicle.semi_axes[1]),
    )
