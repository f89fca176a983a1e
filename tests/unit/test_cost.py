"""Cost terms of eq:GA_cost1..eq:GA_cost6 against hand-written transcriptions."""

import math

import numpy as np
import pytest

from ga_drive_env.cost import CostWeights, cost_params
from ga_drive_env.kernels.chs import TrackTable, wrap_ds
from ga_drive_env.kernels.cost import (
    EXP_CAP,
    ego_gaps,
    input_constraint_cost,
    input_cost,
    obstacle_cost,
    predict_obstacles,
    soft_exp,
    stage_cost,
    state_constraint_cost,
    state_cost,
    terminal_cost,
    trajectory_cost,
)
from ga_drive_env.kernels.ellipse import ellipse_gap_approx
from ga_drive_env.kernels.fastmath import EXP_LIMIT
from ga_drive_env.kernels.obstacles import NO
from ga_drive_env.vehicle import VehicleParams

VEHICLE = VehicleParams()
# distinct values so that a swapped weight, a wrong sign or a lost factor changes the result
WEIGHTS = CostWeights(w2=2.0, w4=3.0, w5=5.0, w6=7.0, w7=11.0, w8=1.3e-5, s1=17.0, s2=1.9e-7,
                      p_yl=2.3, p_yh=2.9, p_delta=3.1, p_tau=3.7e-3, p_u1=4.1, p_u2=4.3e-4,
                      p_obs=0.47, eps_obs=0.053)
C = cost_params(WEIGHTS, VEHICLE, (-1.6, 1.9), 0.12)
X = np.array([12.0, 0.4, 0.3, 7.0, -0.2, 0.25, 0.1, 150.0])
U = np.array([0.3, -800.0])


def straight(length=400.0, n=401):
    return TrackTable(length, length / (n - 1), np.zeros(n), np.zeros(n))


def circle(radius=30.0, n=2001):
    length = 2 * math.pi * radius
    s = np.linspace(0.0, length, n)
    return TrackTable(length, length / (n - 1), s / radius + math.pi / 2, np.full(n, 1 / radius))


def hand_state(x, v_ref):
    s, y, psi, vx, vy, om, de, tau = x
    return 2.0 * y**2 + 3.0 * (vx - v_ref) ** 2 + 5.0 * vy**2 + 7.0 * om**2 + 11.0 * de**2 \
        + 1.3e-5 * tau**2


def hand_state_cnstr(x):
    y, de, tau = x[1], x[6], x[7]
    z = [(2.3, y + 1.6), (2.9, 1.9 - y), (3.1, de + 0.5), (3.1, 0.5 - de),
         (3.7e-3, tau + 1200.0), (3.7e-3, 600.0 - tau)]
    return sum(math.exp(1 - p * zi) for p, zi in z)


def hand_input_cnstr(u):
    z = [(4.1, u[0] + 1.0), (4.1, 1.0 - u[0]), (4.3e-4, u[1] + 5000.0), (4.3e-4, 5000.0 - u[1])]
    return sum(math.exp(1 - p * zi) for p, zi in z)


def test_weights_validation_names_the_field():
    with pytest.raises(ValueError, match="CostWeights.w4"):
        CostWeights(w4=-1.0)
    with pytest.raises(ValueError, match="CostWeights.eps_obs"):
        CostWeights(eps_obs=0.0)
    with pytest.raises(ValueError, match="CostWeights.p_yl"):
        CostWeights(p_yl=float("nan"))


def test_cost_params_bounds_come_from_vehicle_and_track_and_are_cached():
    assert (C.b_yl, C.b_yh) == (-1.6, 1.9)
    assert (C.delta_min, C.delta_max, C.tau_min, C.tau_max) == (-0.5, 0.5, -1200.0, 600.0)
    assert (C.ddelta_min, C.ddelta_max, C.dtau_min, C.dtau_max) == (-1.0, 1.0, -5000.0, 5000.0)
    assert (C.ego_a, C.ego_b) == VEHICLE.semi_axes
    assert WEIGHTS.kernel(VEHICLE, (-1.6, 1.9), 0.12) is C
    with pytest.raises(ValueError, match="track_bounds"):
        cost_params(WEIGHTS, VEHICLE, (1.0, -1.0))


def test_cost_params_dt_is_the_given_horizon_step_or_nan():
    assert C.dt == 0.12
    assert math.isnan(WEIGHTS.kernel(VEHICLE, (-1.6, 1.9)).dt)  # the env's: no horizon
    with pytest.raises(ValueError, match="dt"):
        cost_params(WEIGHTS, VEHICLE, (-1.6, 1.9), 0.0)


def test_state_cost_matches_eq_ga_cost2():
    assert state_cost(X, 8.0, C) == pytest.approx(hand_state(X, 8.0), rel=1e-14)


def test_input_cost_matches_eq_ga_cost3():
    assert input_cost(U, C) == pytest.approx(17.0 * 0.09 + 1.9e-7 * 640000.0, rel=1e-14)


def test_constraint_costs_match_eq_ga_cost4():
    assert state_constraint_cost(X, C) == pytest.approx(hand_state_cnstr(X), rel=1e-13)
    assert input_constraint_cost(U, C) == pytest.approx(hand_input_cnstr(U), rel=1e-13)


def test_exp_penalty_is_e_at_the_bound_and_negligible_far_inside():
    c = cost_params(CostWeights(p_yl=40.0, p_yh=40.0, p_delta=200.0, p_tau=0.1, p_u1=200.0,
                                p_u2=0.05), VEHICLE, (-1.75, 1.75))
    x = np.zeros(8)
    assert state_constraint_cost(x, c) < 1e-20
    x[1] = -1.75  # Z_1 = 0
    assert state_constraint_cost(x, c) == pytest.approx(math.e, rel=1e-12)
    x[1] = 0.0
    x[7] = 600.0  # Z_6 = 0
    assert state_constraint_cost(x, c) == pytest.approx(math.e, rel=1e-12)
    assert input_constraint_cost(np.array([1.0, 0.0]), c) == pytest.approx(math.e, rel=1e-12)
    assert input_constraint_cost(np.array([0.0, -5000.0]), c) == pytest.approx(math.e, rel=1e-12)


def test_soft_exp_is_exp_below_the_cap_then_linear_and_finite():
    assert soft_exp(3.0) == pytest.approx(math.exp(3.0), rel=3e-14)  # polynomial exp
    assert soft_exp(-20.0) == pytest.approx(math.exp(-20.0), rel=3e-14)
    assert soft_exp(EXP_CAP) == pytest.approx(math.exp(EXP_CAP), rel=3e-14)
    assert soft_exp(EXP_CAP + 10.0) == pytest.approx(math.exp(EXP_CAP) * 11.0, rel=3e-14)
    assert soft_exp(-1e6) == pytest.approx(math.exp(-EXP_LIMIT), rel=3e-14)  # floored, > 0
    assert math.isfinite(soft_exp(1e12))
    assert soft_exp(1e12) > soft_exp(1e11)


def test_obstacle_penalty_is_reciprocal_and_clamped_at_overlap():
    gaps = np.array([1.0, 0.0, -0.7])
    expected = 0.47 / (1.0 + 0.053) + 0.47 / 0.053 + 0.47 / 0.053
    assert obstacle_cost(gaps, C) == pytest.approx(expected, rel=1e-14)
    assert obstacle_cost(np.empty(0), C) == 0.0


def test_stage_cost_weighs_the_four_terms_as_eq_ga_cost1():
    gaps = np.array([2.5])
    l_input = 17.0 * 0.09 + 1.9e-7 * 640000.0
    expected = (0.5 * hand_state(X, 7.5) + 0.5 * l_input + hand_state_cnstr(X)
                + hand_input_cnstr(U) + 0.47 / (2.5 + 0.053)) * 0.05
    assert stage_cost(X, U, 7.5, gaps, C, 0.05) == pytest.approx(expected, rel=1e-13)


def test_terminal_cost_matches_eq_ga_cost6():
    gaps = np.array([0.8])
    expected = (0.5 * hand_state(X, 8.0) + hand_state_cnstr(X) + 0.47 / (0.8 + 0.053)) * 0.12
    assert terminal_cost(X, 8.0, gaps, C) == pytest.approx(expected, rel=1e-13)


@pytest.mark.parametrize(("ds", "expected"), [
    (0.0, 0.0), (10.0, 10.0), (-10.0, -10.0), (200.0, 200.0), (-200.0, 200.0),
    (250.0, -150.0), (-250.0, 150.0), (400.0 * 3 + 5.0, 5.0), (-400.0 * 2 - 5.0, -5.0)])
def test_wrap_ds_maps_onto_half_open_half_lap(ds, expected):
    assert wrap_ds(ds, 400.0) == pytest.approx(expected, abs=1e-9)


def test_ego_gap_wraps_s_across_the_lap_start_on_a_straight():
    track = straight()
    x = np.zeros(8)
    x[0] = 3 * track.length - 1.0  # third lap, 1 m before the start line
    obstacles = np.zeros((1, NO))
    obstacles[0, :] = [5.0, 0.0, 0.0, 0.0, 0.0, 2.0, 1.0]
    gaps = np.empty(1)
    ego_gaps(x, obstacles, track, C, gaps)
    assert gaps[0] == pytest.approx(6.0 - 2.0 - 2.0, abs=1e-9)  # head-on: d - a1 - a2
    obstacles[0, 0] = track.length - 9.0  # behind the ego, across no boundary
    ego_gaps(x, obstacles, track, C, gaps)
    assert gaps[0] == pytest.approx(8.0 - 4.0, abs=1e-9)


def test_ego_gap_uses_heading_relative_to_the_road_on_a_circle():
    track = circle()
    s, y, rel = 20.0, 0.3, 0.15
    x = np.zeros(8)
    x[0] = s + track.length
    x[1] = y
    x[2] = s / 30.0 + math.pi / 2 + rel + 2 * math.pi  # world heading: road heading + rel
    obstacles = np.array([[s + 4.0, -1.2, 0.2, 0.0, 0.0, 2.0, 1.0]])
    gaps = np.empty(1)
    ego_gaps(x, obstacles, track, C, gaps)
    expected = ellipse_gap_approx(0.0, y, rel, 2.0, 0.95, 4.0, -1.2, 0.2, 2.0, 1.0)
    assert gaps[0] == pytest.approx(expected, abs=1e-6)


def test_predict_obstacles_moves_at_constant_speed_and_wraps():
    obstacles = np.array([[390.0, -1.3, 0.0, 5.0, 0.1, 2.0, 1.0]])
    out = np.empty((3, 1, NO))
    predict_obstacles(obstacles, 2, 1.0, 400.0, out)
    assert out[:, 0, 0] == pytest.approx([390.0, 395.0, 0.0])
    assert out[:, 0, 1] == pytest.approx([-1.3, -1.2, -1.1])


def test_trajectory_cost_is_eq_ga_cost1():
    track = straight()
    states = np.array([X, X + 0.1, X - 0.2])
    inputs = np.array([U, 0.5 * U])
    obstacles = np.array([[20.0, -1.0, 0.0, 2.0, 0.0, 2.0, 1.0]])
    predictions = np.empty((3, 1, NO))
    predict_obstacles(obstacles, 2, 0.12, track.length, predictions)
    expected = 0.0
    for k in range(3):
        ob = predictions[k, 0]
        gap = ellipse_gap_approx(0.0, states[k, 1], states[k, 2], 2.0, 0.95,
                                 ob[0] - states[k, 0], ob[1], ob[2], ob[5], ob[6])
        l_obs = 0.47 / (max(gap, 0.0) + 0.053)
        if k < 2:
            expected += (0.5 * hand_state(states[k], 8.0) + 0.5 * (
                17.0 * inputs[k, 0] ** 2 + 1.9e-7 * inputs[k, 1] ** 2)
                + hand_state_cnstr(states[k]) + hand_input_cnstr(inputs[k]) + l_obs) * 0.12
        else:
            expected += (0.5 * hand_state(states[k], 8.0) + hand_state_cnstr(states[k])
                         + l_obs) * 0.12
    assert trajectory_cost(states, inputs, 8.0, predictions, track, C) == pytest.approx(
        expected, rel=1e-12)
