"""The NMPC reference as a policy: one IPOPT solve per control period, warm-started.

Each ``act`` shifts the previous solution by the control period (linear in between, the last
input held, as MPPI does), solves GA-MPC's problem from the measured state
(:class:`planners.nmpc.problem.ShootingProblem`) and applies the first input. The plan kept
is the better, under the cost kernel, of IPOPT's solution and the shifted previous one, so a
solve stopped by ``max_iter`` never makes the plan worse than the warm start.

Compute time is not bounded: a solve takes tens to hundreds of milliseconds, and the first
solve with a new obstacle count or sub-step count also builds its solver (about 1 s, up to
7 s at walking pace). ``last_plan.stats`` reports both.
"""

from __future__ import annotations

import math

import numpy as np

from ga_drive_env.action import action_for_rates
from ga_drive_env.info import StepInfo
from ga_drive_env.state import NU
from planners.base import Plan
from planners.context import PolicyContext, parse_info
from planners.guard import ActionGuard
from planners.kernels.planner_model import tyre_table
from planners.mppi import shift_inputs
from planners.nmpc.config import NMPCConfig
from planners.nmpc.problem import ShootingProblem, SolverSettings


class NmpcPolicy:
    """Gradient NMPC (CasADi + IPOPT) behind the :class:`planners.base.Policy` protocol."""

    def __init__(self, context: PolicyContext, config: NMPCConfig | None = None) -> None:
        self.context = context
        self.config = config if config is not None else NMPCConfig()
        cfg = self.config
        track = context.track
        vp = context.vehicle.kernel()
        cp = cfg.weights.kernel(context.vehicle,
                                (float(track.bound_low), float(track.bound_high)))
        self.problem = ShootingProblem(
            track.table(), vp, tyre_table(vp.b, vp.c, vp.e), cp, cfg.n_steps, cfg.model_dt,
            cfg.n_sub, SolverSettings(max_iter=cfg.max_iter, tol=cfg.tol,
                                      acceptable_tol=cfg.acceptable_tol,
                                      print_level=cfg.print_level))
        self._lo = np.array([cp.ddelta_min, cp.dtau_min])
        self._hi = np.array([cp.ddelta_max, cp.dtau_max])
        self._t = np.arange(cfg.n_steps + 1) * cfg.dt
        self.guard = ActionGuard(context)
        self.reset()

    def reset(self, *, seed: int | None = None) -> None:
        """Forget the previous solution (the NMPC draws nothing random; ``seed`` is unused)."""
        self._previous = np.zeros((self.config.n_steps, NU))
        self._last_plan: Plan | None = None
        self._n_fallbacks = 0
        self._n_failed = 0
        self.guard.reset()

    @property
    def last_plan(self) -> Plan | None:
        """The plan behind the latest action, or None before the first."""
        return self._last_plan

    def plan(self, state: np.ndarray, obstacles: np.ndarray, v_ref: float) -> Plan:
        """Solve from ``state`` warm-started by the shifted previous solution; return the plan."""
        guess = np.empty_like(self._previous)
        shift_inputs(self._previous, min(self.context.dt / self.config.dt, 1.0), guess)
        build_before = self.problem.build_time
        sol = self.problem.solve(state, obstacles, v_ref, guess)
        guess_cost, guess_states = self.problem.score(state, guess, v_ref,
                                                      self.problem.predictions(obstacles))
        use_solution = math.isfinite(sol.cost) and not guess_cost < sol.cost
        if not sol.success:
            self._n_failed += 1
        inputs, states, cost = ((sol.inputs, sol.states, sol.cost) if use_solution
                                else (np.clip(guess, self._lo, self._hi), guess_states,
                                      guess_cost))
        stats = {"iterations": float(sol.iterations), "solves": float(sol.solves),
                 "success": float(sol.success), "objective": sol.objective,
                 "solution_cost": sol.cost, "warm_start_cost": guess_cost,
                 "used_solution": float(use_solution), "solve_time": sol.wall_time,
                 "build_time": self.problem.build_time - build_before,
                 "n_failed": float(self._n_failed), "n_fallbacks": float(self._n_fallbacks)}
        return Plan(t=self._t, states=states, inputs=inputs, cost=float(cost), stats=stats)

    def act(self, obs: np.ndarray, info: StepInfo) -> np.ndarray:
        """Normalised env action (2,) for the plan's first input; always finite and in bounds."""
        state, obstacles, v_ref = parse_info(info)
        u = None
        if np.all(np.isfinite(state)) and math.isfinite(v_ref) and np.all(np.isfinite(obstacles)):
            plan = self.plan(state, obstacles, v_ref)
            if np.all(np.isfinite(plan.inputs)):
                u = plan.inputs[0].copy()
                self._previous = plan.inputs.copy()
                self._last_plan = plan
        if u is None:
            self._n_fallbacks += 1
            shifted = np.empty_like(self._previous)
            shift_inputs(self._previous, min(self.context.dt / self.config.dt, 1.0), shifted)
            self._previous = shifted if np.all(np.isfinite(shifted)) else np.zeros_like(shifted)
            u = self._previous[0]
        u = np.clip(u, self._lo, self._hi)
        action = action_for_rates(u, state, self.context.action_mode, self.context.dt,
                                  self.context.vehicle)
        return self.guard(action, state)
