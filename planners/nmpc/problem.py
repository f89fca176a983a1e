"""GA-MPC's optimal-control problem by multiple shooting, solved by IPOPT (CasADi).

Decision variables (scaled by ``X_SCALE``, ``U_SCALE`` and shifted so the start is 0):

| variable       | shape         | meaning                                                   |
|----------------|---------------|-----------------------------------------------------------|
| x_0 .. x_N     | (N + 1, NX)   | states at the horizon steps; x_0 fixed to the measurement |
| u_0 .. u_{N-1} | (N, NU)       | input rates, each held over one horizon step (2N free)    |

Constraints: ``x_{k+1} = F(x_k, u_k)`` (:func:`planners.nmpc.model.interval_function`: the
planner model's ``n_sub`` RK4 model steps of ``model_dt``); bounds
``|u_1| <= ddelta_max``, ``|u_2| <= dtau_max`` on the inputs (the rate bounds, which the
sampling planners clip to) and ``|delta| <= delta_max``, ``tau_min <= tau <= tau_max`` on
every node (the actuator saturation the planner model clips to, module docstring of
:mod:`planners.nmpc.model`). Objective: eq:GA_cost1 over the same steps with the stand-ins
of :mod:`planners.nmpc.cost`.

Parameters of one solve: the measured state, v_ref, the obstacles predicted at each step
(:func:`ga_drive_env.kernels.cost.predict_obstacles`, abscissae unwrapped) and the RK4 step
lengths. One IPOPT solver is built per (obstacle count, most sub-steps per model step) and
kept.

**Ramp-restricted variant** (``solve(..., ramp=True)``): the inputs are GA-MPC's linear
ramps ``u_j(i) = a_j i + b_j`` (eq:GA_prob9), four decision variables instead of 2N, with
the rate bounds as 2N linear constraints. Its optimum is the best plan GA-MPC can represent,
so it splits GA-MPC's gap into search (GA against the ramp optimum) and parametrisation (the
ramp optimum against the free one).

**Sub-step schedule.** The counts of each model step come from the planner model's rollout
of the starting guess; after a solve they are recomputed from the rollout of the solution,
and if any differs the problem is solved again from that solution with the new counts (at
most ``MAX_SCHEDULE_PASSES`` solves).

**Scoring.** The returned cost is always the kernel's: the solution's inputs rolled out by
:func:`planners.kernels.planner_model.rollout` and scored by
:func:`ga_drive_env.kernels.cost.trajectory_cost` (:meth:`planners.problem.PlanningProblem.score`),
exactly as a GA candidate is scored.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ga_drive_env.kernels.chs import wrap_ds
from ga_drive_env.kernels.obstacles import IO_S, NO
from ga_drive_env.state import IU_DDELTA, IU_DTAU, IX_DELTA, IX_S, IX_TAU, NU, NX
from planners.kernels.ga import IG_A1, IG_A2, IG_B1, IG_B2, NG
from planners.kernels.planner_model import rollout
from planners.nmpc.cost import stage_terms
from planners.nmpc.model import (
    MAX_SUBSTEPS,
    interval_function,
    lap_origin,
    road_function,
    step_lengths,
    substep_counts,
)
from planners.problem import PlanningProblem

X_SCALE = np.array([10.0, 1.0, 1.0, 10.0, 1.0, 1.0, 0.5, 500.0])
"""Scale of each state in the decision vector [SI units of the state]."""
U_SCALE = np.array([1.0, 5000.0])
"""Scale of each input in the decision vector [rad/s, N m/s]."""
MAX_SCHEDULE_PASSES = 3
"""Most solves of one problem while its sub-step counts settle [-]."""


@dataclass(frozen=True)
class SolverSettings:
    """IPOPT settings of one problem (see :class:`planners.nmpc.config.NMPCConfig`).

    The acceptable-level settings stop IPOPT where it cycles at a kink (the brake fade,
    :mod:`planners.nmpc.model`): error below ``acceptable_tol`` and the objective changing by
    less than ``acceptable_obj_change_tol`` (relative) for ``acceptable_iter`` iterations.
    """

    max_iter: int = 100
    tol: float = 1e-6
    acceptable_tol: float = 1e-3
    acceptable_obj_change_tol: float = 1e-4
    acceptable_iter: int = 10
    print_level: int = 0


@dataclass(frozen=True)
class Solution:
    """One solve of the problem.

    Attributes:
        inputs: (N, NU) optimised input rates, inside the rate bounds [rad/s, N m/s].
        states: (N + 1, NX) the planner model's rollout of ``inputs`` [SI].
        cost: L_tot of ``inputs`` under the cost kernel [-].
        objective: IPOPT's objective at the solution (with the stand-ins) [-].
        success: IPOPT reported success (or an acceptable point) on the last solve.
        status: IPOPT's return status of the last solve.
        iterations: IPOPT iterations over all solves [-].
        solves: solves while the sub-step counts settled [-].
        wall_time: wall time of the solves, building excluded [s].
    """

    inputs: np.ndarray
    states: np.ndarray
    cost: float
    objective: float
    success: bool
    status: str
    iterations: int
    solves: int
    wall_time: float


class ShootingProblem:
    """The multiple-shooting NLP of one :class:`planners.problem.PlanningProblem`."""

    def __init__(self, problem: PlanningProblem, settings: SolverSettings | None = None) -> None:
        self.problem = problem
        """The planning problem (model, cost, horizon), fixed: the solvers are built on it."""
        self.settings = settings if settings is not None else SolverSettings()
        self._road = road_function(problem.kernel.track)
        self._solvers: dict[tuple[int, int], ca.Function] = {}
        self.build_time = 0.0
        """Wall time spent building solvers so far [s]."""

    # --- building --------------------------------------------------------------------------

    def _solver(self, n_obstacles: int, max_sub: int, ramp: bool) -> ca.Function:
        key = (n_obstacles, max_sub, ramp)
        if key not in self._solvers:
            start = time.perf_counter()
            self._solvers[key] = self._build(n_obstacles, max_sub, ramp)
            self.build_time += time.perf_counter() - start
        return self._solvers[key]

    def _build(self, n_obstacles: int, max_sub: int, ramp: bool) -> ca.Function:
        pk = self.problem.kernel
        n, c = pk.n_steps, pk.cost
        interval = interval_function(self._road, pk.vehicle, pk.n_sub, max_sub)
        zx = ca.SX.sym("zx", NX, n + 1)
        zu = ca.SX.sym("zu", NG if ramp else NU * n)
        x0 = ca.SX.sym("x0", NX)
        v_ref = ca.SX.sym("v_ref")
        obs = ca.SX.sym("obs", NO * n_obstacles, n + 1)
        h = ca.SX.sym("h", pk.n_sub * max_sub, n)
        xs, us = ca.DM(X_SCALE), ca.DM(U_SCALE)
        x = [x0 + xs * zx[:, k] for k in range(n + 1)]
        if ramp:  # genes [a_1, b_1, a_2, b_2], a scaled by 1 / (N - 1) (eq:GA_prob9)
            span = max(n - 1, 1)
            zs = [ca.vertcat(zu[IG_A1] * k / span + zu[IG_B1], zu[IG_A2] * k / span + zu[IG_B2])
                  for k in range(n)]
        else:
            zs = [zu[NU * k:NU * (k + 1)] for k in range(n)]
        u = [us * z for z in zs]
        objective = 0.0
        g = []
        for k in range(n + 1):
            rows = [obs[i * NO:(i + 1) * NO, k] for i in range(n_obstacles)]
            theta_c = self._road(x[k][IX_S])[0]
            last = k == n
            objective += stage_terms(x[k], None if last else u[k], v_ref, theta_c, rows, c,
                                     terminal=last)
            if not last:
                g.append((interval(x[k], u[k], h[:, k]) - x[k + 1]) / xs)
        if ramp:
            g.extend(zs)  # the rate bounds, as linear constraints on the genes
        nlp = {"x": ca.vertcat(ca.vec(zx), zu),
               "p": ca.vertcat(x0, v_ref, ca.vec(obs), ca.vec(h)),
               "f": objective, "g": ca.vertcat(*g)}
        s = self.settings
        opts = {"print_time": False, "ipopt.max_iter": s.max_iter, "ipopt.tol": s.tol,
                "ipopt.acceptable_tol": s.acceptable_tol,
                "ipopt.acceptable_obj_change_tol": s.acceptable_obj_change_tol,
                "ipopt.acceptable_iter": s.acceptable_iter, "ipopt.print_level": s.print_level,
                "ipopt.sb": "yes", "ipopt.mu_strategy": "adaptive"}
        return ca.nlpsol("nmpc", "ipopt", nlp, opts)

    # --- solving ---------------------------------------------------------------------------

    def counts(self, x0: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        """(N * n_sub,) the planner model's sub-steps of each model step under ``inputs``."""
        k = self.problem.kernel
        fine = np.repeat(np.ascontiguousarray(inputs), k.n_sub, axis=0)
        states = np.empty((fine.shape[0] + 1, NX))
        rollout(x0, fine, k.model_dt, 1, k.track, k.vehicle, k.tyre, states)
        return substep_counts(states[:-1], k.model_dt, k.vehicle)

    def solve(self, x0: np.ndarray, obstacles: np.ndarray, v_ref: float,
              guess: np.ndarray, ramp: bool = False) -> Solution:
        """Optimise the inputs from state ``x0`` (NX,), starting from ``guess`` (N, NU).

        Args:
            x0: measured state; ``s`` may be any lap.
            obstacles: (K, NO) latest obstacle measurement.
            v_ref: reference speed [m/s].
            guess: starting inputs [rad/s, N m/s]; the starting states are their rollout
                (with ``ramp``, its least-squares ramp).
            ramp: optimise GA-MPC's linear ramps instead of free inputs (module docstring).
        """
        problem = self.problem
        inputs = problem.clip_inputs(np.asarray(guess, dtype=np.float64))
        if ramp:
            inputs = problem.clip_inputs(self._ramp_inputs(self._fit_ramp(inputs)))
        predictions = problem.predictions(obstacles)
        length = problem.kernel.track.length
        origin = lap_origin(float(x0[IX_S]), length)
        obs = predictions.copy()
        for k in range(obs.shape[0]):  # unwrap relative to the ego's start (module docstring)
            for i in range(obs.shape[1]):
                obs[k, i, IO_S] = x0[IX_S] - origin + wrap_ds(obs[k, i, IO_S] - x0[IX_S],
                                                             length)
        x0_w = np.array(x0, dtype=np.float64)
        x0_w[IX_S] -= origin
        counts = self.counts(x0, inputs)
        states = problem.rollout(x0, inputs)
        iterations, solves, wall, objective = 0, 0, 0.0, math.nan
        success, status = False, "not solved"
        while solves < MAX_SCHEDULE_PASSES:
            max_sub = int(min(max(counts.max(), 1), MAX_SUBSTEPS))
            solver = self._solver(obstacles.shape[0], max_sub, ramp)
            h = step_lengths(counts, problem.kernel.model_dt, max_sub).reshape(problem.n_steps,
                                                                               -1).T
            z0 = self._pack(states, inputs, x0, ramp)
            lbz, ubz, lbg, ubg = self._bounds(x0, ramp)
            p = np.concatenate((x0_w, [v_ref], self._obstacle_block(obs), h.ravel(order="F")))
            start = time.perf_counter()
            try:
                result = solver(x0=z0, p=p, lbx=lbz, ubx=ubz, lbg=lbg, ubg=ubg)
            except RuntimeError as err:  # a failed evaluation; keep the last inputs
                wall += time.perf_counter() - start
                status = f"error: {err}"
                break
            wall += time.perf_counter() - start
            st = solver.stats()
            solves += 1
            iterations += int(st.get("iter_count", 0))
            status = str(st.get("return_status", ""))
            success = bool(st.get("success", False)) or status == "Solved_To_Acceptable_Level"
            objective = float(result["f"])
            z = np.asarray(result["x"]).ravel()
            if not np.all(np.isfinite(z)):
                break
            inputs = problem.clip_inputs(self._inputs(z, ramp))
            states = problem.rollout(x0, inputs)
            new_counts = self.counts(x0, inputs)
            if np.array_equal(new_counts, counts):
                break
            counts = new_counts
        cost, states = problem.score(x0, inputs, v_ref, predictions)
        return Solution(inputs=inputs, states=states, cost=cost, objective=objective,
                        success=success, status=status, iterations=iterations, solves=solves,
                        wall_time=wall)

    # --- packing ---------------------------------------------------------------------------

    def _fit_ramp(self, inputs: np.ndarray) -> np.ndarray:
        """Scaled genes [a_1, b_1, a_2, b_2] of the least-squares ramp through ``inputs``."""
        n = self.problem.n_steps
        span = max(n - 1, 1)
        basis = np.column_stack((np.arange(n) / span, np.ones(n)))
        coef = np.linalg.lstsq(basis, inputs / U_SCALE, rcond=None)[0]  # (2, NU)
        genes = np.empty(NG)
        genes[IG_A1], genes[IG_B1] = coef[:, IU_DDELTA]
        genes[IG_A2], genes[IG_B2] = coef[:, IU_DTAU]
        return genes

    def _ramp_inputs(self, genes: np.ndarray) -> np.ndarray:
        """(N, NU) inputs of the scaled genes [a_1, b_1, a_2, b_2] [rad/s, N m/s]."""
        n = self.problem.n_steps
        k = np.arange(n) / max(n - 1, 1)
        return np.column_stack((genes[IG_A1] * k + genes[IG_B1],
                                genes[IG_A2] * k + genes[IG_B2])) * U_SCALE

    def _pack(self, states: np.ndarray, inputs: np.ndarray, x0: np.ndarray,
              ramp: bool) -> np.ndarray:
        zx = (states - x0) / X_SCALE
        zx[0] = 0.0
        zu = self._fit_ramp(inputs) if ramp else (inputs / U_SCALE).ravel()
        return np.concatenate((zx.ravel(), zu))

    def _inputs(self, z: np.ndarray, ramp: bool) -> np.ndarray:
        n = self.problem.n_steps
        zu = z[NX * (n + 1):]
        return self._ramp_inputs(zu) if ramp else zu.reshape(n, NU) * U_SCALE

    def _bounds(self, x0: np.ndarray, ramp: bool) -> tuple[np.ndarray, ...]:
        """Bounds on the decision vector and on the constraints: (lbz, ubz, lbg, ubg)."""
        n, c = self.problem.n_steps, self.problem.kernel.cost
        lo = np.full((n + 1, NX), -np.inf)
        hi = np.full((n + 1, NX), np.inf)
        lo[:, IX_DELTA] = (c.delta_min - x0[IX_DELTA]) / X_SCALE[IX_DELTA]
        hi[:, IX_DELTA] = (c.delta_max - x0[IX_DELTA]) / X_SCALE[IX_DELTA]
        lo[:, IX_TAU] = (c.tau_min - x0[IX_TAU]) / X_SCALE[IX_TAU]
        hi[:, IX_TAU] = (c.tau_max - x0[IX_TAU]) / X_SCALE[IX_TAU]
        lo[0] = 0.0
        hi[0] = 0.0
        lo_u = np.tile(np.array([c.ddelta_min, c.dtau_min]) / U_SCALE, n)
        hi_u = np.tile(np.array([c.ddelta_max, c.dtau_max]) / U_SCALE, n)
        n_defects = NX * n
        if ramp:
            free = np.full(NG, np.inf)
            return (np.concatenate((lo.ravel(), -free)), np.concatenate((hi.ravel(), free)),
                    np.concatenate((np.zeros(n_defects), lo_u)),
                    np.concatenate((np.zeros(n_defects), hi_u)))
        zeros = np.zeros(n_defects)
        return (np.concatenate((lo.ravel(), lo_u)), np.concatenate((hi.ravel(), hi_u)),
                zeros, zeros)

    @staticmethod
    def _obstacle_block(obs: np.ndarray) -> np.ndarray:
        """Obstacles (N + 1, K, NO) as the column-major (NO K, N + 1) parameter block."""
        return obs.reshape(obs.shape[0], -1).ravel()
