import math

import numpy as np
import pytest

from ga_drive_env.kernels.tire import lateral_force, slip_angles
from ga_drive_env.vehicle import GRAVITY, VehicleParams

P = VehicleParams()
K = P.kernel()


def test_force_is_odd_and_opposes_slip():
    for alpha in (0.01, 0.05, 0.2, 1.0):
        assert lateral_force(alpha, K) < 0.0
        assert lateral_force(-alpha, K) == pytest.approx(-lateral_force(alpha, K), abs=1e-9)
    assert lateral_force(0.0, K) == 0.0


def test_peak_force_is_mu_times_load():
    alphas = np.linspace(0.0, 1.5, 200_001)
    peak = max(abs(lateral_force(a, K)) for a in alphas[::50])
    d = P.mu * P.m * GRAVITY / 4.0
    assert peak == pytest.approx(d, rel=1e-4)


def test_cornering_stiffness_is_bcd():
    h = 1e-7
    slope = -(lateral_force(h, K) - lateral_force(-h, K)) / (2 * h)
    assert slope == pytest.approx(P.b * P.c * P.mu * P.m * GRAVITY / 4.0, rel=1e-6)


def test_slip_angles_follow_eq_ga_model4():
    vx, vy, om, de = 6.0, 0.3, 0.4, 0.1
    eps = P.eps0 * math.exp(-vx)
    af, ar = slip_angles(vx, vy, om, de, K)
    assert af == pytest.approx((vy + P.l_f * om) / (vx + eps) - de, abs=1e-12)
    assert ar == pytest.approx((vy - P.l_r * om) / (vx + eps), abs=1e-12)


@pytest.mark.parametrize("vx", [0.0, -0.69, -0.3, 1e-9])
def test_slip_angles_finite_at_rest_and_reversing(vx):
    af, ar = slip_angles(vx, 0.2, 0.3, 0.5, K)
    assert math.isfinite(af) and math.isfinite(ar)
