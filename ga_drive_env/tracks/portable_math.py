"""Sine, cosine and arctangent in IEEE basic arithmetic: the same bits on every CPU.

glibc's libm picks a variant of ``sin``, ``cos`` and ``atan`` by CPU when it loads (an FMA
variant with FMA and AVX2, else a plain one) and the two differ in the last bit on a small
share of arguments (docs/reproducibility.md); numpy's vectorised ones differ by CPU too.
These are power series evaluated with Python float ``+``, ``-``, ``*``, ``/`` and
``math.sqrt``, each correctly rounded by IEEE 754, and CPython never fuses them, so each
result is the same double everywhere. They are accurate to a few ulp, for geometry that
must be reproducible bit for bit (:mod:`ga_drive_env.tracks.procedural`), not fast.
"""

from __future__ import annotations

import math

HALF_PI = 1.5707963267948966
"""pi / 2 rounded to a double."""
SIN_COS_LIMIT = 4.0
"""Largest |angle| :func:`sin_cos` takes [rad]."""
_SIN = tuple((-1) ** k / math.factorial(2 * k + 1) for k in range(18))
"""Sine series to x^35 (at |x| = 4 the next term is 1e-21 of the sum)."""
_COS = tuple((-1) ** k / math.factorial(2 * k) for k in range(19))
"""Cosine series to x^36."""
_ATAN_TERMS = 24
"""Terms of the arctangent series after two angle halvings (|t| <= tan(pi / 16) < 0.2)."""
_ATAN = tuple((-1) ** k / (2 * k + 1) for k in range(_ATAN_TERMS))


def sin_cos(angle: float) -> tuple[float, float]:
    """``(sin(angle), cos(angle))`` for ``|angle| <= SIN_COS_LIMIT`` [rad].

    Raises:
        ValueError: an angle outside the range (no range reduction is done).
    """
    if not -SIN_COS_LIMIT <= angle <= SIN_COS_LIMIT:
        raise ValueError(f"angle must be in [-{SIN_COS_LIMIT}, {SIN_COS_LIMIT}] rad, got "
                         f"{angle!r}")
    x2 = angle * angle
    s = 0.0
    for coefficient in reversed(_SIN):
        s = s * x2 + coefficient
    c = 0.0
    for coefficient in reversed(_COS):
        c = c * x2 + coefficient
    return s * angle, c


def atan(t: float) -> float:
    """``atan(t)`` [rad] for any finite ``t``."""
    if abs(t) > 1.0:
        return math.copysign(HALF_PI, t) - atan(1.0 / t)
    for _ in range(2):  # atan(t) = 2 atan(t / (1 + sqrt(1 + t^2)))
        t = t / (1.0 + math.sqrt(1.0 + t * t))
    t2 = t * t
    total = 0.0
    for coefficient in reversed(_ATAN):
        total = total * t2 + coefficient
    return 4.0 * total * t
