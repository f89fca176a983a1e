"""The planning problem as the plan kernels take it: one NamedTuple of model, cost and horizon.

Built once per policy by :class:`planners.problem.PlanningProblem` (its ``kernel``), passed
whole to :func:`planners.kernels.ga.plan` and :func:`planners.mppi.mppi_plan`, which unpack
it for the population and rollout kernels.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

from ga_drive_env.kernels.chs import TrackTable
from ga_drive_env.kernels.vehicle import VehicleKernelParams
from planners.kernels.planner_model import TyreTable

if TYPE_CHECKING:  # a shell module; kernels import only kernels
    from ga_drive_env.cost import CostKernelParams


class ProblemKernelParams(NamedTuple):
    """GA-MPC's optimal-control problem for kernels (see :class:`planners.problem.PlanningProblem`).

    Attributes:
        track: track table (heading, curvature, lateral bounds along s).
        vehicle: nominal vehicle kernel parameters, at the planner's friction.
        tyre: tyre table of ``vehicle`` (F / D, the same at every friction).
        cost: cost kernel parameters; ``cost.dt`` is the horizon step [s].
        n_steps: horizon N [-].
        model_dt: model step inside a horizon step [s].
        n_sub: model steps per horizon step [-].
    """

    track: TrackTable
    vehicle: VehicleKernelParams
    tyre: TyreTable
    cost: CostKernelParams
    n_steps: int
    model_dt: float
    n_sub: int
