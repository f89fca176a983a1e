import math

import numpy as np
import pytest

from ga_drive_env.kernels.chs import TrackTable
from ga_drive_env.kernels.vehicle import (
    derivatives,
    integrate,
    n_stable_substeps,
    rk4_step,
)
from ga_drive_env.state import IX_OMEGA, IX_PSI, IX_VX, IX_VY, IX_Y, NX
from ga_drive_env.vehicle import GRAVITY, VehicleParams

P = VehicleParams()
K = P.kernel()


@pytest.fixture(scope="module")
def road(make_straight_table):
    """A 5 km straight road."""
    return make_straight_table(5000.0, 5001)


def reference_derivatives(x, u, theta_c, kappa, p: VehicleParams):
    """Plain transcription of eq:GA_model with eq:GA_model3/4, four-trig form as printed."""
    s, y, psi, vx, vy, om, de, tau = x
    eps = p.eps0 * math.exp(-vx)
    af = (vy + p.l_f * om) / (vx + eps) - de
    ar = (vy - p.l_r * om) / (vx + eps)
    d = p.mu * p.m * GRAVITY / 4

    def pac(a):
        return -d * math.sin(p.c * math.atan(p.b * a + p.e * (math.atan(p.b * a) - p.b * a)))

    ffc, frc = pac(af), pac(ar)
    frl = tau / p.r_r
    faero = p.c_aero * vx**2
    vgx = vx * math.cos(psi) - vy * math.sin(psi)
    vgy = vx * math.sin(psi) + vy * math.cos(psi)
    return np.array([
        (math.cos(theta_c) * vgx + math.sin(theta_c) * vgy) / (1 - kappa * y),
        -math.sin(theta_c) * vgx + math.cos(theta_c) * vgy,
        om,
        om * vy + 2 * frl / p.m - 2 * ffc * math.sin(de) / p.m - faero / p.m,
        -om * vx + 2 * frc / p.m + 2 * ffc * math.cos(de) / p.m,
        2 / p.j * (-frc * p.l_r + ffc * p.l_f * math.cos(de)),
        u[0],
        u[1],
    ])


@pytest.mark.parametrize("x", [
    [12.0, 0.4, 0.9, 7.5, 0.3, 0.2, 0.08, 250.0],
    [3.0, -1.2, -2.5, 2.0, -0.4, -0.5, -0.3, -400.0],
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.45, 0.0],
])
def test_derivatives_match_independent_transcription(x):
    x = np.array(x)
    u = np.array([0.3, -1500.0])
    theta_c, kappa = 0.7, 1 / 9.2
    out = np.empty(NX)
    derivatives(x, u, theta_c, kappa, K, out)
    if x[IX_VX] < 0.5 and x[7] < 0:  # brake fade region is ours, not the paper's
        pytest.skip("brake fade")
    np.testing.assert_allclose(out, reference_derivatives(x, u, theta_c, kappa, P),
                               rtol=1e-12, atol=1e-9)


def test_hand_computed_straight_line_values():
    # Straight road, no slip: only drive force and aero act on V_x.
    x = np.array([0.0, 0.5, 0.0, 10.0, 0.0, 0.0, 0.0, 300.0])
    out = np.empty(NX)
    derivatives(x, np.zeros(2), 0.0, 0.0, K, out)
    assert out[IX_VX] == pytest.approx((2 * 300 / 0.3 - 0.38 * 100) / 1200, abs=1e-12)
    assert out[0] == pytest.approx(10.0)
    assert out[IX_Y] == 0.0 and out[IX_VY] == 0.0 and out[IX_OMEGA] == 0.0
    # Heading error of 0.1 rad on a left curve of radius 10 m, at y = 0.5 m.
    x[IX_PSI] = 0.1
    derivatives(x, np.zeros(2), 0.0, 0.1, K, out)
    assert out[0] == pytest.approx(10 * math.cos(0.1) / (1 - 0.05), abs=1e-12)
    assert out[IX_Y] == pytest.approx(10 * math.sin(0.1), abs=1e-12)


def test_coasting_loses_speed_through_aero_only(road):
    x = np.array([0.0, 0.0, 0.0, 15.0, 0.0, 0.0, 0.0, 0.0])
    work = np.empty((5, NX))
    t = 10.0
    integrate(x, np.zeros(2), 0.01, 1000, road, K, x, work)
    v_exact = 15.0 / (1 + P.c_aero * 15.0 * t / P.m)  # dv/dt = -c v^2 / M
    assert x[IX_VX] == pytest.approx(v_exact, rel=1e-9)
    assert x[IX_Y] == 0.0 and x[IX_VY] == 0.0


def test_left_and_right_steering_mirror(road):
    work = np.empty((5, NX))
    left = np.array([0.0, 0.0, 0.0, 8.0, 0.0, 0.0, 0.0, 100.0])
    right = left.copy()
    integrate(left, np.array([0.4, 0.0]), 0.01, 300, road, K, left, work)
    integrate(right, np.array([-0.4, 0.0]), 0.01, 300, road, K, right, work)
    assert left[IX_Y] > 1.0 and left[IX_OMEGA] > 0
    mirror = np.array([1, -1, -1, 1, -1, -1, -1, 1.0])
    np.testing.assert_allclose(right, mirror * left, atol=1e-9)


def test_finite_from_rest_with_full_steering(road):
    work = np.empty((5, NX))
    for tau in (0.0, 600.0, -1200.0):
        x = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5, tau])
        integrate(x, np.array([1.0, 5000.0]), 0.01, 500, road, K, x, work)
        assert np.all(np.isfinite(x))
        assert abs(x[6]) <= P.delta_max and P.tau_min <= x[7] <= P.tau_max


def test_brakes_do_not_drive_backwards(road):
    work = np.empty((5, NX))
    x = np.array([0.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0, -1200.0])
    integrate(x, np.zeros(2), 0.01, 500, road, K, x, work)
    assert -1e-6 <= x[IX_VX] < 0.5


def test_rk4_is_fourth_order():
    x0 = np.array([0.0, 0.2, 0.05, 8.0, 0.0, 0.1, 0.2, 200.0])
    u = np.array([-0.3, 500.0])
    work = np.empty((5, NX))
    track = TrackTable(1000.0, 1.0, np.linspace(0, 2 * np.pi, 1001), np.full(1001, 0.02))

    def run(h):
        x = x0.copy()
        for _ in range(int(round(0.48 / h))):
            rk4_step(x, u, h, track, K, x, work)
        return x

    ref = run(0.0025)
    e1 = np.linalg.norm(run(0.04) - ref)
    e2 = np.linalg.norm(run(0.02) - ref)
    assert 12.0 < e1 / e2 < 20.0  # 2^4 = 16


def test_integrate_equals_repeated_rk4_steps_when_not_stiff(road):
    x0 = np.array([0.0, 0.2, 0.05, 8.0, 0.0, 0.1, 0.2, 200.0])
    u = np.array([-0.3, 500.0])
    work = np.empty((5, NX))
    assert n_stable_substeps(8.0, 0.01, K) == 1
    a = x0.copy()
    integrate(a, u, 0.01, 5, road, K, a, work)
    b = x0.copy()
    for _ in range(5):
        rk4_step(b, u, 0.01, road, K, b, work)
    np.testing.assert_array_equal(a, b)


def test_substeps_grow_at_low_speed():
    assert n_stable_substeps(0.0, 0.06, K) > n_stable_substeps(4.0, 0.06, K) >= 1
    # At rest the V_y mode alone has rate 4 B C D / (M eps0); one 0.06 s step would diverge.
    rate = 4 * P.b * P.c * P.peak_force / (P.m * P.eps0)
    assert n_stable_substeps(0.0, 0.06, K) >= math.ceil(0.06 * rate / 2.785)


def test_substeps_of_a_non_finite_speed_is_one():
    assert n_stable_substeps(math.nan, 0.01, K) == 1
    assert n_stable_substeps(math.inf, 0.01, K) == 1


def test_low_speed_turn_radius_tends_to_kinematic(road):
    # At walking pace the tyres barely slip: alpha_f = alpha_r = 0 in eq:GA_model4 gives
    # omega = delta (V_x + eps) / (l_f + l_r) and V_y = l_r omega (the paper's kinematic-like
    # behaviour at low speed, eps included).
    x = np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.2, 0.0])
    work = np.empty((5, NX))
    integrate(x, np.zeros(2), 0.01, 300, road, K, x, work)
    vx = x[IX_VX]
    omega = 0.2 * (vx + P.eps0 * math.exp(-vx)) / P.wheelbase
    assert x[IX_OMEGA] == pytest.approx(omega, rel=0.02)
    assert x[IX_VY] == pytest.approx(P.l_r * omega, rel=0.05)


def test_lateral_acceleration_never_exceeds_friction_limit(road):
    x = np.array([0.0, 0.0, 0.0, 12.0, 0.0, 0.0, 0.5, 600.0])
    work = np.empty((5, NX))
    d = np.empty(NX)
    for _ in range(200):
        integrate(x, np.zeros(2), 0.01, 1, road, K, x, work)
        derivatives(x, np.zeros(2), 0.0, 0.0, K, d)
        a_lat = d[IX_VY] + x[IX_OMEGA] * x[IX_VX]
        assert abs(a_lat) <= P.mu * GRAVITY * (1 + 1e-9)
