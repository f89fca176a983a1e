"""The NMPC reference as a policy: one IPOPT solve per control period, warm-started.

Each ``act`` shifts the previous solution by the control period (linear in between, the last
input held, as MPPI does), solves GA-MPC's problem from the measured state
(:class:`planners.nmpc.problem.ShootingProblem` on the policy's
:class:`planners.problem.PlanningProblem`) and applies the first input. The plan kept
is the better, under the cost kernel, of IPOPT's solution and the shifted previous one, so a
solve stopped by ``max_iter`` never makes the plan worse than the warm start.

Compute time is not bounded: a solve takes tens to hundreds of milliseconds, and the first
solve with a new obstacle count or sub-step count also builds its solver (about 1 s, up to
7 s at walking pace). ``last_plan.stats`` reports both.
"""

from __future__ import annotations

import math

import numpy as np

from ga_drive_env.state import NU
from planners.base import Plan
from planners.context import PolicyContext
from planners.mppi import shift_inputs
from planners.nmpc.config import NMPCConfig
from planners.nmpc.problem import ShootingProblem, SolverSettings
from planners.planner import ProblemPlanner


class NmpcPolicy(ProblemPlanner):
    """Gradient NMPC (CasADi + IPOPT) behind the :class:`planners.base.Policy` protocol.

    The shell is :class:`planners.planner.ProblemPlanner`'s; :attr:`solver` is the IPOPT
    problem built on its :attr:`problem`.
    """

    config: NMPCConfig

    def __init__(self, context: PolicyContext, config: NMPCConfig | None = None) -> None:
        config = config if config is not None else NMPCConfig()
        super().__init__(context, config)
        self.solver = ShootingProblem(
            self.problem, SolverSettings(max_iter=config.max_iter, tol=config.tol,
                                         acceptable_tol=config.acceptable_tol,
                                         print_level=config.print_level))

    def restart(self, seed: int | None) -> None:
        """Forget the previous solution (the NMPC draws nothing random; ``seed`` is unused)."""
        self._previous = np.zeros((self.config.n_steps, NU))
        self._n_failed = 0

    def set_friction(self, mu: float) -> None:
        """Not supported: the solvers are built for the context's friction."""
        raise NotImplementedError("NmpcPolicy builds its IPOPT solvers for one friction")

    def _shifted_previous(self) -> np.ndarray:
        shifted = np.empty_like(self._previous)
        shift_inputs(self._previous, min(self.control_steps, 1.0), shifted)
        return shifted

    def plan(self, state: np.ndarray, obstacles: np.ndarray, v_ref: float) -> Plan:
        """Solve from ``state`` warm-started by the shifted previous solution; return the plan."""
        guess = self._shifted_previous()
        build_before = self.solver.build_time
        sol = self.solver.solve(state, obstacles, v_ref, guess)
        guess_cost, guess_states = self.problem.score(state, guess, v_ref,
                                                      self.problem.predictions(obstacles))
        use_solution = math.isfinite(sol.cost) and not guess_cost < sol.cost
        if not sol.success:
            self._n_failed += 1
        inputs, states, cost = ((sol.inputs, sol.states, sol.cost) if use_solution
                                else (self.problem.clip_inputs(guess), guess_states,
                                      guess_cost))
        if np.all(np.isfinite(inputs)):
            self._previous = inputs.copy()
        stats = {"iterations": float(sol.iterations), "solves": float(sol.solves),
                 "success": float(sol.success), "objective": sol.objective,
                 "solution_cost": sol.cost, "warm_start_cost": guess_cost,
                 "used_solution": float(use_solution), "solve_time": sol.wall_time,
                 "build_time": self.solver.build_time - build_before,
                 "n_failed": float(self._n_failed)}
        return Plan(t=self.problem.t, states=states, inputs=inputs, cost=float(cost),
                    stats=stats)

    def fallback_input(self) -> np.ndarray:
        """The previous solution shifted by the control period (kept as the new one), first input.

        Zero rates, kept too, if the shifted solution is not finite.
        """
        shifted = self._shifted_previous()
        self._previous = shifted if np.all(np.isfinite(shifted)) else np.zeros_like(shifted)
        return self._previous[0]
