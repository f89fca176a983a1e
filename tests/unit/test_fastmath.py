"""Polynomial sine/cosine and exponential (ga_drive_env.kernels.fastmath) against ``math``."""

import math

import numpy as np
import pytest

from ga_drive_env.kernels.fastmath import EXP_LIMIT, exp_clamped, sincos


@pytest.mark.parametrize("x", [0.0, 1e-300, 0.5, -0.5, math.pi / 2, math.pi, -math.pi, 3.0,
                               2 * math.pi, 7.5, -40.0, 99.9])
def test_sincos_matches_math_at_hand_points(x):
    s, c = sincos(x)
    assert s == pytest.approx(math.sin(x), abs=1e-14)
    assert c == pytest.approx(math.cos(x), abs=1e-14)


def test_sincos_on_a_dense_grid_and_identity():
    xs = np.linspace(-100.0, 100.0, 200_001)
    worst = max(max(abs(sincos(x)[0] - math.sin(x)), abs(sincos(x)[1] - math.cos(x)))
                for x in xs[::7])
    assert worst < 1e-14
    s, c = sincos(0.3)
    assert s * s + c * c == pytest.approx(1.0, abs=1e-15)


@pytest.mark.parametrize("x", [0.0, 1.0, -1.0, 10.0, -10.0, 33.3, -49.0, 50.0, -50.0])
def test_exp_matches_math_within_its_range(x):
    assert exp_clamped(x) == pytest.approx(math.exp(x), rel=3e-14)


def test_exp_clamps_outside_its_range_and_is_exact_at_zero():
    assert exp_clamped(0.0) == 1.0
    assert exp_clamped(1e6) == pytest.approx(math.exp(EXP_LIMIT), rel=3e-14)
    assert exp_clamped(-1e6) == pytest.approx(math.exp(-EXP_LIMIT), rel=3e-14)
    xs = np.linspace(-EXP_LIMIT, EXP_LIMIT, 100_001)
    worst = max(abs(exp_clamped(x) / math.exp(x) - 1.0) for x in xs[::3])
    assert worst < 3e-14
