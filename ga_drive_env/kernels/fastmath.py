"""Sine, cosine and exponential as polynomials, so loops over a population vectorise.

Numba has no vector versions of ``math.sin``/``math.exp`` here (no SVML), so a loop that calls
them runs one candidate at a time. These are plain arithmetic (floor, multiply-add), which
LLVM turns into AVX instructions over several candidates at once. Accuracy, asserted in
``tests/unit/test_fastmath.py``: ``sincos`` within 1e-14 of ``math`` for |x| <= 100 rad,
``exp_clamped`` within a relative 3e-14 on [-50, 50].
"""

from __future__ import annotations

import math

from numba import njit

TWO_PI_HI = 6.283185307179586
"""2 pi rounded to a double [-]."""
TWO_PI_LO = 2.4492935982947064e-16
"""2 pi - TWO_PI_HI, so the range reduction keeps the low bits [-]."""
EXP_LIMIT = 50.0
"""``exp_clamped`` clamps its argument to [-EXP_LIMIT, EXP_LIMIT] [-]."""


@njit(cache=True, inline="always")
def sincos(x):
    """``(sin x, cos x)`` for any finite ``x`` [rad].

    Reduces ``x`` to r in [-pi, pi], evaluates the Taylor series of sin and cos at ``r / 2``
    (terms to degree 19 and 20, truncation below 1e-16 on [-pi/2, pi/2]) and doubles the angle.
    """
    k = math.floor(x * (0.5 / math.pi) + 0.5)
    h = 0.5 * ((x - k * TWO_PI_HI) - k * TWO_PI_LO)
    z = h * h
    s = h * (1.0 + z * (-1.0 / 6.0 + z * (1.0 / 120.0 + z * (-1.0 / 5040.0 + z * (
        1.0 / 362880.0 + z * (-1.0 / 39916800.0 + z * (1.0 / 6227020800.0 + z * (
            -1.0 / 1307674368000.0 + z * (1.0 / 355687428096000.0 + z * (
                -1.0 / 121645100408832000.0))))))))))
    c = 1.0 + z * (-0.5 + z * (1.0 / 24.0 + z * (-1.0 / 720.0 + z * (1.0 / 40320.0 + z * (
        -1.0 / 3628800.0 + z * (1.0 / 479001600.0 + z * (-1.0 / 87178291200.0 + z * (
            1.0 / 20922789888000.0 + z * (-1.0 / 6402373705728000.0 + z * (
                1.0 / 2432902008176640000.0))))))))))
    return 2.0 * s * c, c * c - s * s


@njit(cache=True, inline="always")
def exp_clamped(x):
    """``exp(x)`` for ``x`` clamped to [-EXP_LIMIT, EXP_LIMIT] [-].

    ``exp(x) = exp(x / 128)^128``: a Taylor series to degree 14 on |x / 128| <= 0.39
    (truncation below 1e-18), then seven squarings (which multiply the rounding error by 128).
    """
    t = min(max(x, -EXP_LIMIT), EXP_LIMIT) * (1.0 / 128.0)
    e = 1.0 + t * (1.0 + t * (1.0 / 2.0 + t * (1.0 / 6.0 + t * (1.0 / 24.0 + t * (
        1.0 / 120.0 + t * (1.0 / 720.0 + t * (1.0 / 5040.0 + t * (1.0 / 40320.0 + t * (
            1.0 / 362880.0 + t * (1.0 / 3628800.0 + t * (1.0 / 39916800.0 + t * (
                1.0 / 479001600.0 + t * (1.0 / 6227020800.0 + t * (
                    1.0 / 87178291200.0))))))))))))))
    e = e * e  # seven squarings, written out: a loop here stops the caller's vectorisation
    e = e * e
    e = e * e
    e = e * e
    e = e * e
    e = e * e
    return e * e
