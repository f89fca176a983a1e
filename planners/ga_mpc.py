"""GA-MPC: the paper's genetic-algorithm NMPC as a policy (a thin shell over ``ga_kernels``).

Each ``act`` runs one :func:`planners.kernels.ga.plan` call: the whole evolution (50 x 10
candidates by default) of the linear-ramp inputs ``u_j(i) = a_j i + b_j`` over a horizon of
N = 20 steps of 0.12 s, each candidate integrated by the env's own model
(:mod:`planners.kernels.planner_model`: 0.06 s RK4, sub-stepped at low speed, the whole
population in lockstep) with the planner's nominal vehicle, and scored by eq:GA_cost1. The
applied input is the best candidate's ``b`` (eq:GA_prob9 at i = 0), converted to the env's
action.

The shell is :class:`planners.planner.ProblemPlanner`'s (info parsing, the fallback to the
previous solution one control period on, ``last_plan``, the action through the shared
:class:`planners.guard.ActionGuard`); the problem is its
:class:`planners.problem.PlanningProblem`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ga_drive_env.checks import check_count
from ga_drive_env.state import NU, NX
from planners.base import Plan
from planners.context import PolicyContext
from planners.horizon import HorizonConfig
from planners.kernels.ga import IG_A1, IG_A2, IG_B1, IG_B2, N_KEPT, NG, GAKernelParams
from planners.kernels.ga import plan as ga_plan
from planners.planner import ProblemPlanner


@dataclass(frozen=True)
class GAConfig(HorizonConfig):
    """Settings of the GA-MPC planner (paper §IV; defaults in docs/design.md §8.3).

    The horizon, model step and weights are :class:`planners.horizon.HorizonConfig`'s.
    """

    n_pop: int = 50
    """Population size N_pop [-]; at least 12 (elite, 9 variational, one crossover pair)."""
    n_gen: int = 10
    """Generations N_gen, each one evaluated population [-]."""
    var: float = 0.1
    """Relative variation of b in the 9 variational candidates [-] (fig:GA_2)."""
    mut_threshold: float = 0.8
    """beta_th of eq:GA_prob8: a gene mutates when its uniform draw is >= this [-]."""
    mut_range: float = 0.3
    """alpha_mut is drawn uniformly in [-mut_range, mut_range] (eq:GA_prob8) [-]."""
    input_limits: tuple[float, float] = (1.0, 5000.0)
    """lim_u1 [rad/s], lim_u2 [N m/s] of the random candidates (eq:GA_prob3); at most the
    vehicle's rate bounds."""
    shift_previous: bool = False
    """Option: shift the previous solution by the elapsed control period before reusing it."""
    additive_mutation: float = 0.05
    """Option: additive mutation step, a fraction of lim (0 = the paper's rule) [-].

    On by default because it measurably helps: with the paper's purely multiplicative rule a
    gene at zero never moves, so the zero solution (first plan, or a straight) fills the
    population through elitism and roulette and the car coasts until errors grow (measured
    effect in docs/tuning.md §2)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_count("GAConfig", "n_pop", self.n_pop, N_KEPT + 2)
        check_count("GAConfig", "n_gen", self.n_gen, 1)
        for name, lo, hi in (("var", 0.0, 1.0), ("mut_threshold", 0.0, 1.0),
                             ("mut_range", 0.0, 1.0), ("additive_mutation", 0.0, 1.0)):
            value = getattr(self, name)
            if not (math.isfinite(value) and lo <= value <= hi):
                raise ValueError(f"GAConfig.{name} must be in [{lo}, {hi}], got {value!r}")
        if (len(self.input_limits) != 2
                or not all(math.isfinite(v) and v > 0 for v in self.input_limits)):
            raise ValueError(f"GAConfig.input_limits must be two finite values > 0, "
                             f"got {self.input_limits!r}")

    @cached_property
    def _kernel(self) -> GAKernelParams:
        return GAKernelParams(
            n_pop=self.n_pop, n_gen=self.n_gen, var=self.var,
            mut_threshold=self.mut_threshold, mut_range=self.mut_range,
            add_mut=self.additive_mutation, lim_u1=float(self.input_limits[0]),
            lim_u2=float(self.input_limits[1]))

    def kernel(self) -> GAKernelParams:
        """The settings as the NamedTuple the GA kernels take (built once)."""
        return self._kernel


def shift_ramp(genes: np.ndarray, fraction: float) -> np.ndarray:
    """The ramp ``a i + b`` re-based ``fraction`` of a horizon step later: b += a fraction."""
    shifted = np.array(genes, dtype=np.float64)
    shifted[IG_B1] += shifted[IG_A1] * fraction
    shifted[IG_B2] += shifted[IG_A2] * fraction
    return shifted


def ramp_at(genes: np.ndarray, index: float) -> np.ndarray:
    """(NU,) input of the ramp ``a i + b`` at a (fractional) step ``index`` [rad/s, N m/s]."""
    return np.array([genes[IG_A1] * index + genes[IG_B1], genes[IG_A2] * index + genes[IG_B2]])


class GaMpcPolicy(ProblemPlanner):
    """The paper's GA-MPC behind the :class:`planners.base.Policy` protocol.

    The shell is :class:`planners.planner.ProblemPlanner`'s; the warm start is the previous
    plan's genes (eq:GA_prob2).
    """

    config: GAConfig

    def __init__(self, context: PolicyContext, config: GAConfig | None = None) -> None:
        config = config if config is not None else GAConfig()
        vehicle = context.vehicle
        for k, bound, name in ((0, vehicle.ddelta_max, "ddelta_max"),
                               (1, vehicle.dtau_max, "dtau_max")):
            if config.input_limits[k] > bound:
                raise ValueError(f"GAConfig.input_limits[{k}] ({config.input_limits[k]}) "
                                 f"exceeds VehicleParams.{name} ({bound})")
        self._no_record = np.empty((0, config.n_pop, config.n_steps, NU))
        super().__init__(context, config)

    def restart(self, seed: int | None) -> None:
        """Forget the previous solution; seed the GA's generator."""
        self._rng = np.random.default_rng(seed)
        self._previous = np.zeros(NG)

    def plan(self, state: np.ndarray, obstacles: np.ndarray, v_ref: float,
             recorded: np.ndarray | None = None) -> Plan:
        """Run one GA plan from ``state`` and return it (``inputs[0]`` is the applied input).

        Args:
            state: (NX,) current state.
            obstacles: (K, NO) latest obstacle measurement.
            v_ref: reference speed [m/s].
            recorded: (n_gen, P, N, NU) written with each generation's candidate inputs, or
                None (the benchmark replays them to time the evaluations alone).
        """
        cfg = self.config
        previous = self._previous.copy()
        if cfg.shift_previous:
            previous = shift_ramp(previous, self.control_steps)
        best = np.empty(NG)
        states = np.empty((cfg.n_steps + 1, NX))
        inputs = np.empty((cfg.n_steps, NU))
        history = np.empty(cfg.n_gen)
        cost, n_nonfinite = ga_plan(state, v_ref, obstacles, previous, cfg.kernel(),
                                    self.problem.kernel, self._rng, best, states, inputs,
                                    history, self._no_record if recorded is None else recorded)
        stats = {"generations": float(cfg.n_gen), "best_cost": float(cost),
                 "best_fitness": 1.0 / cost if math.isfinite(cost) and cost > 0 else 0.0,
                 "first_generation_cost": float(history[0]),
                 "n_rollouts": float(cfg.n_pop + (cfg.n_gen - 1) * (cfg.n_pop - 1)),
                 "n_nonfinite": float(n_nonfinite)}
        if np.all(np.isfinite(best)) and np.all(np.isfinite(inputs[0])):
            self._previous = best
        return Plan(t=self.problem.t, states=states, inputs=inputs, cost=float(cost),
                    stats=stats)

    def fallback_input(self) -> np.ndarray:
        """The previous solution's ramp one control period on [rad/s, N m/s]."""
        return ramp_at(self._previous, self.control_steps)
