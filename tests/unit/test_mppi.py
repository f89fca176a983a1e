"""MPPI weights, update, warm start and the one-call plan kernel."""

import math

import numpy as np
import pytest
from conftest import TableTrack, straight_table

from ga_drive_env.cost import CostWeights, cost_params
from ga_drive_env.kernels.obstacles import NO
from ga_drive_env.vehicle import VehicleParams
from planners.context import PolicyContext
from planners.kernels.planner_model import tyre_table
from planners.kernels.problem import ProblemKernelParams
from planners.mppi import (
    MPPIConfig,
    MppiPolicy,
    control_term,
    draw_noise,
    mppi_plan,
    mppi_update,
    mppi_weights,
    shift_inputs,
)

VEHICLE = VehicleParams()
VP = VEHICLE.kernel()
TYRE = tyre_table(VP.b, VP.c, VP.e)
CONFIG = MPPIConfig()
CP = cost_params(CostWeights(), VEHICLE, (-1.75, 1.75), CONFIG.dt)
M = CONFIG.kernel()
N = CONFIG.n_steps


def straight(length=1000.0, n=2001):
    return straight_table(length, n)


def run_plan(x0, seed, m=M, nominal=None):
    nominal = np.zeros((N, 2)) if nominal is None else nominal.copy()
    states = np.empty((N + 1, 8))
    history = np.empty(m.n_iter)
    problem = ProblemKernelParams(straight(), VP, TYRE, CP, N, CONFIG.model_dt, CONFIG.n_sub)
    cost, n_bad = mppi_plan(x0, 8.0, np.zeros((0, NO)), nominal, m, problem,
                            np.random.default_rng(seed), states, history)
    return cost, n_bad, nominal, states


def test_config_validation_names_the_field():
    with pytest.raises(ValueError, match="MPPIConfig.temperature"):
        MPPIConfig(temperature=0.0)
    with pytest.raises(ValueError, match="MPPIConfig.sigma"):
        MPPIConfig(sigma=(0.3, -1.0))
    with pytest.raises(ValueError, match="MPPIConfig.dt"):
        MPPIConfig(model_dt=0.05)
    for bad in (1.0, -0.1, True, float("nan")):
        with pytest.raises(ValueError, match=r"MPPIConfig.noise_correlation must be in \[0, 1\)"):
            MPPIConfig(noise_correlation=bad)


@pytest.mark.parametrize("rho", [0.0, 0.5, 0.9])
def test_control_term_is_u_sigma_inverse_eps_of_the_ar1_covariance(rho):
    # an independent implementation: Sigma_tt' = sigma^2 rho^|t - t'| per input, solved densely
    rng = np.random.default_rng(3)
    n, sigma = 20, (0.3, 1500.0)
    nominal, noise = rng.normal(size=(n, 2)) * sigma, rng.normal(size=(n, 2)) * sigma
    lag = np.abs(np.subtract.outer(np.arange(n), np.arange(n)))
    expected = sum(nominal[:, j] @ np.linalg.solve(sigma[j] ** 2 * rho ** lag, noise[:, j])
                   for j in range(2))
    assert control_term(nominal, noise, rho, *sigma) == pytest.approx(expected, rel=1e-9)


def test_correlated_noise_has_the_stated_variance_and_lag_one_correlation():
    m = MPPIConfig(noise_correlation=0.8, n_samples=20001).kernel()
    noise = np.empty((m.n_samples, N, 2))
    draw_noise(m, np.random.default_rng(0), noise)
    assert np.all(noise[0] == 0.0)
    eps = noise[1:]
    for j, sigma in enumerate((0.3, 1500.0)):
        assert np.std(eps[:, :, j], axis=0) == pytest.approx(np.full(N, sigma), rel=0.03)
        lag1 = np.mean(eps[:, 1:, j] * eps[:, :-1, j]) / sigma ** 2
        assert lag1 == pytest.approx(0.8, abs=0.02)
        lag5 = np.mean(eps[:, 5:, j] * eps[:, :-5, j]) / sigma ** 2
        assert lag5 == pytest.approx(0.8 ** 5, abs=0.02)


def test_weights_are_the_softmin_of_costs():
    costs = np.array([3.0, 1.0, np.inf, 2.0, np.nan])
    w = np.empty(5)
    assert mppi_weights(costs, 0.5, w)
    e = np.exp(-(np.array([3.0, 1.0, 2.0]) - 1.0) / 0.5)
    np.testing.assert_allclose(w[[0, 1, 3]], e / e.sum(), rtol=1e-14)
    assert w[2] == 0.0 and w[4] == 0.0
    assert not mppi_weights(np.full(3, np.inf), 0.5, np.empty(3))


def test_update_adds_the_weighted_noise():
    rng = np.random.default_rng(0)
    nominal = rng.normal(size=(4, 2))
    noise = rng.normal(size=(3, 4, 2))
    w = np.array([0.2, 0.5, 0.3])
    out = np.empty((4, 2))
    mppi_update(nominal, noise, w, out)
    np.testing.assert_allclose(out, nominal + np.tensordot(w, noise, axes=1), rtol=1e-14)


def test_update_moves_toward_the_optimum_of_a_toy_quadratic():
    rng = np.random.default_rng(1)
    target = np.linspace(-1.0, 1.0, 10)[:, None] * np.array([0.5, 2.0])
    nominal = np.zeros((10, 2))
    w = np.empty(400)
    out = np.empty_like(nominal)
    for _ in range(30):
        noise = rng.normal(size=(400, 10, 2)) * np.array([0.2, 0.8])
        costs = (((nominal + noise - target) / [0.5, 2.0]) ** 2).sum(axis=(1, 2))
        mppi_weights(costs, 1.0, w)
        mppi_update(nominal, noise, w, out)
        nominal = out.copy()
    scaled_error = np.abs((nominal - target) / [0.5, 2.0]).max()  # 1.0 at the start
    assert scaled_error < 0.2


def test_shift_interpolates_and_holds_the_last_input():
    nominal = np.array([[0.0, 10.0], [1.0, 20.0], [2.0, 40.0]])
    out = np.empty_like(nominal)
    shift_inputs(nominal, 0.25, out)
    np.testing.assert_allclose(out, [[0.25, 12.5], [1.25, 25.0], [2.0, 40.0]])


@pytest.mark.parametrize("rho", [0.0, 0.9])
def test_plan_is_deterministic_and_in_bounds(rho):
    x0 = np.array([5.0, 0.8, 0.25, 7.0, 0.0, 0.0, 0.0, 0.0])
    m = MPPIConfig(noise_correlation=rho).kernel()
    a = run_plan(x0, 4, m)
    b = run_plan(x0, 4, m)
    c = run_plan(x0, 5, m)
    np.testing.assert_array_equal(a[2], b[2])
    assert not np.array_equal(a[2], c[2])
    assert np.all(np.abs(a[2][:, 0]) <= 1.0) and np.all(np.abs(a[2][:, 1]) <= 5000.0)
    assert math.isfinite(a[0]) and a[1] == 0
    np.testing.assert_array_equal(a[3][0], x0)


def test_plan_steers_back_from_the_edge():
    x0 = np.array([5.0, 1.0, 0.25, 7.0, 0.0, 0.0, 0.0, 0.0])
    cost, _, nominal, states = run_plan(x0, 0)
    assert nominal[0, 0] < 0.0
    assert np.abs(states[:, 1]).max() < 1.75


def test_plan_stays_finite_for_a_non_finite_state():
    cost, n_bad, nominal, _ = run_plan(np.full(8, np.nan), 0)
    assert cost == math.inf and n_bad == 500
    assert np.all(np.isfinite(nominal))


def test_policy_acts_in_bounds_and_deterministically():
    ctx = PolicyContext(track=TableTrack(straight()))
    info = {"state": np.array([0.0, 0.3, 0.0, 8.0, 0.0, 0.0, 0.0, 0.0]),
            "obstacles": np.array([[15.0, 0.0, 0.0, 0.0, 0.0, 2.0, 1.0]]), "v_ref": 8.0}
    actions = []
    for _ in range(2):
        policy = MppiPolicy(ctx)
        policy.reset(seed=9)
        actions.append([policy.act(np.zeros(1), info) for _ in range(3)])
    np.testing.assert_array_equal(actions[0], actions[1])
    assert np.all(np.abs(actions[0]) <= 1.0)
    assert policy.last_plan.states.shape == (21, 8)
    assert policy.last_plan.stats["n_rollouts"] == 500
    bad = dict(info, state=np.full(8, np.nan))
    action = policy.act(np.zeros(1), bad)
    assert np.all(np.isfinite(action)) and np.all(np.abs(action) <= 1.0)


def test_action_the_shell_cannot_form_is_replaced_by_the_guard():
    ctx = PolicyContext(track=TableTrack(straight()), action_mode="absolute")
    policy = MppiPolicy(ctx)
    policy.reset(seed=0)
    info = {"state": np.full(8, np.nan), "obstacles": np.zeros((0, 7)), "v_ref": 8.0}
    np.testing.assert_array_equal(policy.act(np.zeros(1), info), [0.0, 0.0])
    assert policy.guard.stats == {"n_actions": 1.0, "n_nonfinite": 1.0, "n_clipped": 0.0}
