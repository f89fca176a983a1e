"""The shell GA-MPC, MPPI and the NMPC reference share: info in, plan, fallback, action out.

Each ``act`` of a :class:`ProblemPlanner`:

1. reads ``info["state"]``, ``info["obstacles"]`` and ``info["v_ref"]``
   (:func:`planners.context.parse_info`), never the plant's friction;
2. if they are finite, runs the planner's :meth:`~ProblemPlanner.plan` from its warm start
   (the plan, when finite, becomes the next warm start);
3. applies the plan's first input if the plan is finite, and keeps the plan as
   ``last_plan`` (its ``stats`` with ``n_fallbacks``); otherwise falls back to the warm
   start one control period on (:meth:`~ProblemPlanner.fallback_input`, zero rates if that
   is not finite either), counted in ``stats["n_fallbacks"]``;
4. clips the input to the rate bounds, converts it to the env's action
   (:func:`ga_drive_env.action.action_for_rates`) and hands it to the shared
   :class:`planners.guard.ActionGuard` (shape, finiteness, [-1, 1]).

Subclasses own their optimiser and its warm start: :meth:`~ProblemPlanner.plan`,
:meth:`~ProblemPlanner.fallback_input` and :meth:`~ProblemPlanner.restart` (what ``reset``
forgets). The problem itself is :attr:`ProblemPlanner.problem`
(:class:`planners.problem.PlanningProblem`), built once from the context and the config.
"""

from __future__ import annotations

import dataclasses
import math
from abc import ABC, abstractmethod

import numpy as np

from ga_drive_env.action import action_for_rates
from ga_drive_env.info import StepInfo
from planners.base import Plan
from planners.context import PolicyContext, parse_info
from planners.guard import ActionGuard
from planners.horizon import HorizonConfig
from planners.problem import PlanningProblem


class ProblemPlanner(ABC):
    """A :class:`planners.base.Policy` that optimises the inputs of a :class:`PlanningProblem`.

    Attributes:
        context: what the policy may know.
        config: the planner's settings (a :class:`planners.horizon.HorizonConfig`).
        problem: the planning problem (replaced by :meth:`set_friction`).
        guard: the action guard every action passes.
    """

    def __init__(self, context: PolicyContext, config: HorizonConfig) -> None:
        self.context = context
        self.config = config
        self.problem = PlanningProblem.from_context(context, config)
        self.guard = ActionGuard(context)
        self.reset()

    @property
    def control_steps(self) -> float:
        """The control period in horizon steps [-] (the warm start's shift)."""
        return self.context.dt / self.problem.dt

    @abstractmethod
    def restart(self, seed: int | None) -> None:
        """Forget the warm start; seed any randomness (part of :meth:`reset`)."""

    @abstractmethod
    def plan(self, state: np.ndarray, obstacles: np.ndarray, v_ref: float) -> Plan:
        """Plan from the finite ``state`` (NX,); a finite plan becomes the next warm start."""

    @abstractmethod
    def fallback_input(self) -> np.ndarray:
        """(NU,) the warm start one control period on (the input when no finite plan exists)."""

    def reset(self, *, seed: int | None = None) -> None:
        """Forget the previous episode's warm start, plan and counters; seed the planner."""
        self._last_plan: Plan | None = None
        self._n_plans = 0
        self._n_fallbacks = 0
        self.guard.reset()
        self.restart(seed)

    @property
    def last_plan(self) -> Plan | None:
        """The plan behind the latest action, or None before the first."""
        return self._last_plan

    @property
    def stats(self) -> dict[str, float]:
        """Counters since the last reset: plans run and fallbacks taken."""
        return {"n_plans": float(self._n_plans), "n_fallbacks": float(self._n_fallbacks)}

    def set_friction(self, mu: float) -> None:
        """Plan from the next ``act`` on with tyre-road friction ``mu`` [-] (kept by ``reset``).

        The hook of :mod:`planners.adaptive`; see :meth:`PlanningProblem.with_friction`.
        """
        self.problem = self.problem.with_friction(mu)

    def act(self, obs: np.ndarray, info: StepInfo) -> np.ndarray:
        """Normalised env action (2,) for the plan's first input; always finite and in bounds."""
        state, obstacles, v_ref = parse_info(info)
        u = None
        if np.all(np.isfinite(state)) and math.isfinite(v_ref) and np.all(np.isfinite(obstacles)):
            plan = self.plan(state, obstacles, v_ref)
            self._n_plans += 1
            if np.all(np.isfinite(plan.inputs)):
                u = plan.inputs[0]
                self._last_plan = dataclasses.replace(
                    plan, stats={**plan.stats, "n_fallbacks": float(self._n_fallbacks)})
        if u is None:
            self._n_fallbacks += 1
            u = self.fallback_input()
            if not np.all(np.isfinite(u)):
                u = np.zeros_like(u)
        u = self.problem.clip_inputs(u)
        action = action_for_rates(u, state, self.context.action_mode, self.context.dt,
                                  self.context.vehicle)
        return self.guard(action, state)
