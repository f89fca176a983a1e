"""The planners' model (planners.kernels.planner_model): tyre table, sub-step rule,
Jacobian, and the lockstep population against one candidate at a time."""

import math

import numpy as np
import pytest

from ga_drive_env.kernels.tire import lateral_force
from ga_drive_env.kernels.vehicle import derivatives
from ga_drive_env.state import IX_OMEGA, IX_VY, NX
from ga_drive_env.vehicle import VehicleParams
from planners.kernels.planner_model import (
    R_U1,
    R_U2,
    R_X,
    advance,
    fastest_rate,
    interpolate,
    lateral_jacobian,
    n_substeps,
    population_work,
    rollout,
    tyre_cell,
    tyre_table,
)

VP = VehicleParams().kernel()
TYRE = tyre_table(VP.b, VP.c, VP.e)


@pytest.fixture(scope="module")
def track(make_straight_table):
    """A 2 km straight road."""
    return make_straight_table(2000.0, 4001)


def table_force(alpha):
    u = tyre_cell(alpha, VP.b, TYRE.dz, TYRE.force.shape[0])
    return VP.mu * VP.fz * interpolate(TYRE.force, u)


def test_tyre_table_matches_eq_ga_model3_everywhere():
    alphas = np.linspace(-3.0, 3.0, 30_001)
    exact = np.array([lateral_force(a, VP) for a in alphas])
    tabled = np.array([table_force(a) for a in alphas])
    assert np.max(np.abs(tabled - exact)) < 0.02  # N, of a peak force D = 2060 N
    # coarser far out, where the grid in z is (F still varies: 553 N at 50 rad, 322 N at inf)
    for alpha in (-1e6, -50.0, 10.0, 50.0, 1e6):
        assert table_force(alpha) == pytest.approx(lateral_force(alpha, VP), abs=0.2)
    assert table_force(0.0) == pytest.approx(0.0, abs=1e-9)
    assert table_force(0.05) == pytest.approx(-table_force(-0.05), rel=1e-12)  # odd


def test_tyre_cell_keeps_nan_and_infinite_slip_inside_the_table():
    n = TYRE.force.shape[0]
    for alpha in (math.nan, math.inf, -math.inf, 1e300, -1e300):
        u = tyre_cell(alpha, VP.b, TYRE.dz, n)
        assert 0.0 <= u < n - 1


def test_lateral_jacobian_matches_finite_differences_of_the_plant():
    x = np.array([0.0, 0.3, 0.1, 7.0, 0.4, 0.3, 0.12, 80.0])
    u = np.zeros(2)
    h = 1e-6

    def rates_at(vy, om):
        xx = x.copy()
        xx[IX_VY], xx[IX_OMEGA] = vy, om
        out = np.empty(NX)
        derivatives(xx, u, 0.0, 0.0, VP, out)
        return np.array([out[IX_VY], out[IX_OMEGA]])

    vx, vy, om, delta = x[3], x[IX_VY], x[IX_OMEGA], x[6]
    fd = np.column_stack([(rates_at(vy + h, om) - rates_at(vy - h, om)) / (2 * h),
                          (rates_at(vy, om + h) - rates_at(vy, om - h)) / (2 * h)])
    inv = 1.0 / (vx + VP.eps0 * math.exp(-vx))
    alpha_f = (vy + VP.l_f * om) * inv - delta
    alpha_r = (vy - VP.l_r * om) * inv
    k_f = (lateral_force(alpha_f + h, VP) - lateral_force(alpha_f - h, VP)) / (2 * h)
    k_r = (lateral_force(alpha_r + h, VP) - lateral_force(alpha_r - h, VP)) / (2 * h)
    jac = np.array(lateral_jacobian(vx, math.cos(delta), k_f, k_r, inv, VP)).reshape(2, 2)
    np.testing.assert_allclose(jac, fd, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("vx", [0.0, 0.5, 2.0, 4.0, 8.0, 18.0])
def test_fastest_rate_is_the_largest_eigenvalue_at_zero_slip(vx):
    k0 = -VP.b * VP.c * VP.mu * VP.fz
    inv = 1.0 / (vx + VP.eps0 * math.exp(-vx))
    jac = np.array(lateral_jacobian(vx, 1.0, k0, k0, inv, VP)).reshape(2, 2)
    assert fastest_rate(vx, VP) == pytest.approx(np.max(np.abs(np.linalg.eigvals(jac))),
                                                 rel=1e-12)


def test_substeps_keep_rk4_stable_and_are_one_at_speed():
    assert n_substeps(8.0, 0.06, VP) == 1.0
    assert n_substeps(4.0, 0.06, VP) == 1.0
    assert n_substeps(0.0, 0.06, VP) == math.ceil(0.06 * fastest_rate(0.0, VP) / 2.5)
    assert n_substeps(math.nan, 0.06, VP) == 1.0
    for vx in np.linspace(0.0, 20.0, 81):
        m = n_substeps(vx, 0.06, VP)
        assert 0.06 / m * fastest_rate(vx, VP) <= 2.5 + 1e-12


def test_lockstep_trajectories_do_not_depend_on_the_other_candidates(track):
    """Fast candidates idle (h = 0) or leave the pass while slow ones take extra sub-steps.

    40 candidates from rest to 12 m/s: enough for the vectorised loops, and a mix of 1 to 8
    sub-steps per model step, so the compacted further sub-steps are exercised too.
    """
    rng = np.random.default_rng(3)
    speeds = np.concatenate([[0.0, 0.3], rng.uniform(0.0, 12.0, 38)])
    starts = [np.array([0.0, 0.2, 0.0, v, 0.0, 0.0, 0.05, 50.0]) for v in speeds]
    inputs = [np.column_stack([rng.uniform(-0.3, 0.3, 20), rng.uniform(-2000, 2000, 20)])
              for _ in starts]
    alone = []
    for x0, u in zip(starts, inputs, strict=True):
        states = np.empty((21, NX))
        rollout(x0, u, 0.06, 2, track, VP, TYRE, states)
        alone.append(states[-1])
    assert n_substeps(0.0, 0.06, VP) == 8.0 and n_substeps(12.0, 0.06, VP) == 1.0
    # all as one population: columns with different states and sub-step counts
    n = len(starts)
    work = population_work(starts[0], n)
    for j, x0 in enumerate(starts):
        work[R_X:R_X + NX, j] = x0
    for k in range(20):
        for j in range(n):
            work[R_U1, j], work[R_U2, j] = inputs[j][k]
        advance(work, 0.06, 2, track, VP, TYRE)
    for j in range(n):
        np.testing.assert_array_equal(work[R_X:R_X + NX, j], alone[j])
