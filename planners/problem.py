"""The planning problem: GA-MPC's optimal-control problem, built once per planner.

One object holds what every planner over this problem (GA-MPC, MPPI, the NMPC reference)
and the studies on it (plan timing, optimality gap) need: the horizon (N steps of ``dt``,
each integrated in ``n_sub`` model steps of ``model_dt``), the nominal vehicle at the
planner's friction with its tyre table, the cost kernel parameters (weights, the bounds
they act on, the horizon step), and the track table. :meth:`PlanningProblem.from_context`
builds it from a :class:`planners.context.PolicyContext` and the planner's
:class:`planners.horizon.HorizonConfig`; :attr:`PlanningProblem.kernel` is the NamedTuple
the plan kernels take. Friction changes (the adaptive planners) go through
:meth:`PlanningProblem.with_friction`; everything else is fixed for the planner's life.

The scoring methods are the one definition of "the cost of a plan" outside the sampling
kernels: inputs clipped to the rate bounds, rolled out by the planner model, L_tot by the
cost kernel, exactly as a GA candidate is scored.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ga_drive_env.kernels.cost import predict_obstacles, trajectory_cost
from ga_drive_env.kernels.obstacles import NO
from ga_drive_env.state import NX
from planners.context import PolicyContext
from planners.horizon import HorizonConfig
from planners.kernels.planner_model import rollout, tyre_table
from planners.kernels.population import evaluate_population
from planners.kernels.problem import ProblemKernelParams


@dataclass(frozen=True)
class PlanningProblem:
    """The planners' optimal-control problem (module docstring); replaced, never mutated.

    Attributes:
        kernel: the problem as the plan kernels take it.
    """

    kernel: ProblemKernelParams

    @classmethod
    def from_context(cls, context: PolicyContext, horizon: HorizonConfig) -> PlanningProblem:
        """The problem of a planner with settings ``horizon`` on ``context``'s road and car.

        The cost's bounds are the nominal ones (the track table moves them with the road's
        edges along s), its horizon step is ``horizon.dt``.
        """
        track = context.track
        vehicle = context.vehicle.kernel()
        cost = horizon.weights.kernel(context.vehicle,
                                      (float(track.bound_low), float(track.bound_high)),
                                      horizon.dt)
        return cls(ProblemKernelParams(
            track=track.table(), vehicle=vehicle,
            tyre=tyre_table(vehicle.b, vehicle.c, vehicle.e), cost=cost,
            n_steps=horizon.n_steps, model_dt=horizon.model_dt, n_sub=horizon.n_sub))

    def with_friction(self, mu: float) -> PlanningProblem:
        """This problem planned with tyre-road friction ``mu`` [-] (``self`` if unchanged).

        Only the model's peak force D = mu F_z changes: the tyre table is F / D, the same at
        every mu.
        """
        mu = float(mu)
        if mu == self.mu:
            return self
        k = self.kernel
        return dataclasses.replace(self, kernel=k._replace(vehicle=k.vehicle._replace(mu=mu)))

    @property
    def mu(self) -> float:
        """Friction the problem's model plans with [-]."""
        return self.kernel.vehicle.mu

    @property
    def n_steps(self) -> int:
        """Horizon N [-]."""
        return self.kernel.n_steps

    @property
    def dt(self) -> float:
        """Horizon step [s] (the cost's, eq:GA_cost1)."""
        return self.kernel.cost.dt

    @cached_property
    def t(self) -> np.ndarray:
        """(N + 1,) times of a plan's states from now [s]."""
        return np.arange(self.n_steps + 1) * self.dt

    @cached_property
    def input_low(self) -> np.ndarray:
        """(NU,) lower rate bounds [rad/s, N m/s]."""
        return np.array([self.kernel.cost.ddelta_min, self.kernel.cost.dtau_min])

    @cached_property
    def input_high(self) -> np.ndarray:
        """(NU,) upper rate bounds [rad/s, N m/s]."""
        return np.array([self.kernel.cost.ddelta_max, self.kernel.cost.dtau_max])

    def clip_inputs(self, inputs: np.ndarray) -> np.ndarray:
        """``inputs`` (..., NU) clipped to the rate bounds (a new array)."""
        return np.clip(inputs, self.input_low, self.input_high)

    def predictions(self, obstacles: np.ndarray) -> np.ndarray:
        """(N + 1, K, NO) constant-velocity obstacle predictions at the horizon steps."""
        out = np.empty((self.n_steps + 1, obstacles.shape[0], NO))
        predict_obstacles(np.ascontiguousarray(obstacles, dtype=np.float64), self.n_steps,
                          self.dt, self.kernel.track.length, out)
        return out

    def rollout(self, x0: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        """(N + 1, NX) the planner model's states under ``inputs`` (N, NU), held per step."""
        k = self.kernel
        states = np.empty((inputs.shape[0] + 1, NX))
        rollout(x0, np.ascontiguousarray(inputs), k.model_dt, k.n_sub, k.track, k.vehicle,
                k.tyre, states)
        return states

    def score(self, x0: np.ndarray, inputs: np.ndarray, v_ref: float,
              predictions: np.ndarray) -> tuple[float, np.ndarray]:
        """Kernel L_tot of ``inputs`` clipped to the rate bounds, and the states they give."""
        u = np.ascontiguousarray(self.clip_inputs(inputs), dtype=np.float64)
        states = self.rollout(x0, u)
        return (float(trajectory_cost(states, u, v_ref, predictions, self.kernel.track,
                                      self.kernel.cost)), states)

    def evaluate(self, x0: np.ndarray, inputs: np.ndarray, v_ref: float,
                 predictions: np.ndarray, costs: np.ndarray, first: int = 0) -> None:
        """L_tot of candidates ``first..P-1`` of ``inputs`` (P, N, NU) into ``costs`` (P,).

        The sampling planners' own evaluation
        (:func:`planners.kernels.population.evaluate_population`), for studies that time it.
        """
        k = self.kernel
        evaluate_population(x0, inputs, first, v_ref, predictions, k.model_dt, k.n_sub,
                            k.track, k.vehicle, k.tyre, k.cost, costs)
