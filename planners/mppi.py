"""MPPI (Williams et al., information-theoretic MPC) on the GA's rollout and cost kernels.

The fairest peer of the GA: same model (:func:`ga_drive_env.kernels.vehicle.integrate` at
0.06 s, nominal friction), same cost (eq:GA_cost1), same horizon (20 x 0.12 s), same rollout
budget per plan (500 trajectories). The budget is spent as **one iteration of 500 samples**,
the standard MPPI of Williams et al.: the importance-sampling estimate of the optimal input
improves with the number of samples of one batch, whereas ten iterations of 50 samples would
re-centre on noisy 50-sample estimates; the warm start (the previous solution shifted by the
control period) already provides the iteration over time. ``n_iter`` can trade samples for
iterations at equal budget.

| symbol   | meaning                                                        | unit         |
|----------|----------------------------------------------------------------|--------------|
| U        | nominal input sequence (N, NU), held over each horizon step    | rad/s, N m/s |
| rho      | noise correlation between consecutive steps, in [0, 1)         | -            |
| eps_k    | noise of sample k, AR(1): eps_k,0 = sigma w_0,                 | rad/s, N m/s |
|          | eps_k,t = rho eps_k,t-1 + sqrt(1 - rho^2) sigma w_t, w ~ N(0, 1) |            |
| Sigma    | covariance of eps_k over the horizon, sigma^2 rho^abs(t - t')  | per input    |
| S_k      | L_tot(U + eps_k) + lambda U^T Sigma^-1 eps_k                   | -            |
| lambda   | temperature                                                    | -            |
| w_k      | exp(-(S_k - min S) / lambda) / sum, zero for non-finite S_k    | -            |
| U'       | U + sum_k w_k eps_k, clipped to the rate bounds                | rad/s, N m/s |

Sample 0 is the nominal itself (eps_0 = 0), so the update never ignores the warm start;
rho = 0 (the default) is white noise.
Noise is drawn serially from the ``np.random.Generator``; rollouts run in parallel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np
from numba import njit

from ga_drive_env.checks import check_count, check_positive
from ga_drive_env.kernels.cost import predict_obstacles, trajectory_cost
from ga_drive_env.kernels.obstacles import NO
from ga_drive_env.state import IU_DDELTA, IU_DTAU, NU, NX
from planners.base import Plan
from planners.context import PolicyContext
from planners.horizon import HorizonConfig
from planners.kernels.planner_model import rollout
from planners.kernels.population import evaluate_population
from planners.planner import ProblemPlanner


class MppiKernelParams(NamedTuple):
    """Settings of one MPPI plan, for kernels (see :class:`MPPIConfig`).

    The horizon and the model's steps are the problem's
    (:class:`planners.kernels.problem.ProblemKernelParams`).
    """

    n_samples: int
    n_iter: int
    temperature: float
    sigma_u1: float
    sigma_u2: float
    rho: float


@dataclass(frozen=True)
class MPPIConfig(HorizonConfig):
    """Settings of the MPPI planner (horizon and budget equal to the GA's defaults).

    The horizon, model step and weights are :class:`planners.horizon.HorizonConfig`'s.
    """

    n_samples: int = 500
    """Sampled trajectories per iteration [-]."""
    n_iter: int = 1
    """Iterations per plan [-]; the rollout budget is ``n_samples * n_iter``."""
    temperature: float = 0.02
    """lambda of the exponential weights [-] (same unit as L_tot).

    Small against the cost differences between samples (0.001-0.01 on a straight): higher
    temperatures average near-equal weights of noise, plan far above the optimum and drive
    slower (docs/optimality.md §4, trials in docs/tuning.md §3).
    """
    sigma: tuple[float, float] = (0.3, 1500.0)
    """Noise standard deviation on the input rates [rad/s, N m/s]."""
    noise_correlation: float = 0.0
    """rho of the AR(1) noise between horizon steps [-], in [0, 1); 0 is white noise."""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_count("MPPIConfig", "n_samples", self.n_samples, 2)
        check_count("MPPIConfig", "n_iter", self.n_iter, 1)
        check_positive("MPPIConfig", "temperature", self.temperature)
        if len(self.sigma) != 2 or not all(math.isfinite(v) and v > 0 for v in self.sigma):
            raise ValueError(f"MPPIConfig.sigma must be two finite values > 0, got {self.sigma!r}")
        if not (isinstance(self.noise_correlation, (int, float))
                and not isinstance(self.noise_correlation, bool)
                and 0.0 <= self.noise_correlation < 1.0):
            raise ValueError("MPPIConfig.noise_correlation must be in [0, 1), got "
                             f"{self.noise_correlation!r}")

    @cached_property
    def _kernel(self) -> MppiKernelParams:
        return MppiKernelParams(
            n_samples=self.n_samples, n_iter=self.n_iter,
            temperature=self.temperature, sigma_u1=float(self.sigma[0]),
            sigma_u2=float(self.sigma[1]), rho=float(self.noise_correlation))

    def kernel(self) -> MppiKernelParams:
        """The settings as the NamedTuple the MPPI kernel takes (built once)."""
        return self._kernel


@njit(cache=True)
def mppi_weights(costs, temperature, out):
    """w_k = exp(-(S_k - min S) / lambda) / sum_j (...); zero for non-finite S_k.

    Returns:
        False (and all-zero weights) when no cost is finite.
    """
    lowest = math.inf
    for k in range(costs.shape[0]):
        if costs[k] < lowest:
            lowest = costs[k]
    if not math.isfinite(lowest):
        out[:] = 0.0
        return False
    total = 0.0
    for k in range(costs.shape[0]):
        w = math.exp(-(costs[k] - lowest) / temperature) if math.isfinite(costs[k]) else 0.0
        out[k] = w
        total += w
    for k in range(costs.shape[0]):
        out[k] /= total
    return True


@njit(cache=True)
def mppi_update(nominal, noise, weights, out):
    """U' = U + sum_k w_k eps_k: nominal (N, NU), noise (K, N, NU), weights (K,), out (N, NU)."""
    out[:] = nominal
    for k in range(noise.shape[0]):
        w = weights[k]
        if w == 0.0:
            continue
        for i in range(noise.shape[1]):
            for j in range(noise.shape[2]):
                out[i, j] += w * noise[k, i, j]


@njit(cache=True)
def shift_inputs(nominal, fraction, out):
    """Warm start: the sequence ``fraction`` of a step later, linear in between, last held."""
    n = nominal.shape[0]
    for i in range(n):
        nxt = min(i + 1, n - 1)
        for j in range(nominal.shape[1]):
            out[i, j] = (1.0 - fraction) * nominal[i, j] + fraction * nominal[nxt, j]


@njit(cache=True)
def draw_noise(m, rng, noise):
    """Fill noise (K, N, NU) with AR(1) samples of correlation ``m.rho``; sample 0 is zero.

    eps_0 = sigma w_0, eps_t = rho eps_t-1 + sqrt(1 - rho^2) sigma w_t keeps the variance
    sigma^2 at every step; draws are serial, in sample, step, input order.
    """
    innovation_u1 = math.sqrt(1.0 - m.rho ** 2) * m.sigma_u1
    innovation_u2 = math.sqrt(1.0 - m.rho ** 2) * m.sigma_u2
    noise[0] = 0.0
    for k in range(1, noise.shape[0]):
        noise[k, 0, IU_DDELTA] = m.sigma_u1 * rng.standard_normal()
        noise[k, 0, IU_DTAU] = m.sigma_u2 * rng.standard_normal()
        for i in range(1, noise.shape[1]):
            noise[k, i, IU_DDELTA] = (m.rho * noise[k, i - 1, IU_DDELTA]
                                      + innovation_u1 * rng.standard_normal())
            noise[k, i, IU_DTAU] = (m.rho * noise[k, i - 1, IU_DTAU]
                                    + innovation_u2 * rng.standard_normal())


@njit(cache=True)
def control_term(nominal, noise, rho, sigma_u1, sigma_u2):
    """U^T Sigma^-1 eps for AR(1) noise of correlation ``rho`` (Williams et al.'s term).

    With the whitening w_0 = x_0 / sigma, w_t = (x_t - rho x_t-1) / (sigma sqrt(1 - rho^2)),
    Sigma^-1 = L^T L, so U^T Sigma^-1 eps = sum_t w_t(U) w_t(eps); at rho = 0 it is
    sum_t U_t eps_t / sigma^2. nominal and noise are (N, NU).
    """
    total = (nominal[0, IU_DDELTA] * noise[0, IU_DDELTA] / sigma_u1 ** 2
             + nominal[0, IU_DTAU] * noise[0, IU_DTAU] / sigma_u2 ** 2)
    scale = 1.0 - rho ** 2
    for i in range(1, nominal.shape[0]):
        total += ((nominal[i, IU_DDELTA] - rho * nominal[i - 1, IU_DDELTA])
                  * (noise[i, IU_DDELTA] - rho * noise[i - 1, IU_DDELTA])
                  / (sigma_u1 ** 2 * scale)
                  + (nominal[i, IU_DTAU] - rho * nominal[i - 1, IU_DTAU])
                  * (noise[i, IU_DTAU] - rho * noise[i - 1, IU_DTAU])
                  / (sigma_u2 ** 2 * scale))
    return total


@njit(cache=True)
def mppi_plan(x0, v_ref, obstacles, nominal, m, problem, rng, states, history):
    """One MPPI plan (all iterations in one call); ``nominal`` (N, NU) is updated in place.

    Args:
        x0: (NX,) current state.
        v_ref: reference speed [m/s].
        obstacles: (K, NO) latest obstacle measurement.
        nominal: (N, NU) warm-start inputs, overwritten with the plan [rad/s, N m/s].
        m: :class:`MppiKernelParams`.
        problem: :class:`planners.kernels.problem.ProblemKernelParams` (model at the
            planner's friction, cost, horizon N of ``cost.dt``).
        rng: ``np.random.Generator``.
        states: (N + 1, NX) written with the plan's predicted states.
        history: (n_iter,) written with the lowest sampled S of each iteration.

    Returns:
        ``(cost, n_nonfinite)``: L_tot of the returned plan and the number of samples with a
        non-finite cost.
    """
    n = problem.n_steps
    track, vp, tyre, cp = problem.track, problem.vehicle, problem.tyre, problem.cost
    predictions = np.empty((n + 1, obstacles.shape[0], NO))
    predict_obstacles(obstacles, n, cp.dt, track.length, predictions)
    noise = np.empty((m.n_samples, n, NU))
    samples = np.empty((m.n_samples, n, NU))
    costs = np.empty(m.n_samples)
    weights = np.empty(m.n_samples)
    updated = np.empty((n, NU))
    n_nonfinite = 0
    for it in range(m.n_iter):
        draw_noise(m, rng, noise)
        for k in range(m.n_samples):
            for i in range(n):
                samples[k, i, IU_DDELTA] = nominal[i, IU_DDELTA] + noise[k, i, IU_DDELTA]
                samples[k, i, IU_DTAU] = nominal[i, IU_DTAU] + noise[k, i, IU_DTAU]
        evaluate_population(x0, samples, 0, v_ref, predictions, problem.model_dt,
                            problem.n_sub, track, vp, tyre, cp, costs)
        lowest = math.inf
        for k in range(m.n_samples):
            if not math.isfinite(costs[k]):
                n_nonfinite += 1
                continue
            costs[k] += m.temperature * control_term(nominal, noise[k], m.rho, m.sigma_u1,
                                                     m.sigma_u2)
            lowest = min(lowest, costs[k])
        history[it] = lowest
        if mppi_weights(costs, m.temperature, weights):
            mppi_update(nominal, noise, weights, updated)
            nominal[:] = updated
        for i in range(n):
            nominal[i, IU_DDELTA] = min(max(nominal[i, IU_DDELTA], cp.ddelta_min), cp.ddelta_max)
            nominal[i, IU_DTAU] = min(max(nominal[i, IU_DTAU], cp.dtau_min), cp.dtau_max)
    if not np.all(np.isfinite(x0)):
        states[:] = np.nan
        return math.inf, n_nonfinite
    rollout(x0, nominal, problem.model_dt, problem.n_sub, track, vp, tyre, states)
    return trajectory_cost(states, nominal, v_ref, predictions, track, cp), n_nonfinite


class MppiPolicy(ProblemPlanner):
    """MPPI behind the :class:`planners.base.Policy` protocol, warm-started by shifting.

    The shell is :class:`planners.planner.ProblemPlanner`'s; the warm start is the previous
    plan's inputs shifted by the control period (the fallback's input is its first).
    """

    config: MPPIConfig

    def __init__(self, context: PolicyContext, config: MPPIConfig | None = None) -> None:
        super().__init__(context, config if config is not None else MPPIConfig())

    def restart(self, seed: int | None) -> None:
        """Zero the nominal inputs; seed the noise generator."""
        self._rng = np.random.default_rng(seed)
        self._nominal = np.zeros((self.config.n_steps, NU))

    def plan(self, state: np.ndarray, obstacles: np.ndarray, v_ref: float) -> Plan:
        """Run one MPPI plan from ``state`` and the shifted previous plan; return it."""
        cfg = self.config
        nominal = self._nominal.copy()
        states = np.empty((cfg.n_steps + 1, NX))
        history = np.empty(cfg.n_iter)
        cost, n_bad = mppi_plan(state, v_ref, obstacles, nominal, cfg.kernel(),
                                self.problem.kernel, self._rng, states, history)
        if np.all(np.isfinite(nominal)):
            self._nominal = np.empty_like(nominal)
            shift_inputs(nominal, min(self.control_steps, 1.0), self._nominal)
        return Plan(t=self.problem.t, states=states, inputs=nominal, cost=float(cost),
                    stats={"iterations": float(cfg.n_iter),
                           "n_rollouts": float(cfg.n_iter * cfg.n_samples),
                           "best_sample_cost": float(history[-1]),
                           "n_nonfinite": float(n_bad)})

    def fallback_input(self) -> np.ndarray:
        """The first input of the shifted previous plan [rad/s, N m/s]."""
        return self._nominal[0]
