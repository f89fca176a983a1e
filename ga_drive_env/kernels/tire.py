"""Pacejka lateral tyre (paper eq:GA_model3) and slip angles (eq:GA_model4).

| symbol   | meaning                                       | unit | paper label   |
|----------|-----------------------------------------------|------|---------------|
| alpha    | slip angle of a wheel                         | rad  | eq:GA_model4  |
| B, C, E  | Pacejka stiffness, shape, curvature factors   | -    | eq:GA_model3  |
| D        | peak force, mu * F_z, F_z = M g / 4           | N    | eq:GA_model3  |
| eps      | eps0 * exp(-V_x), keeps V_x + eps > 0         | m/s  | eq:GA_model4  |

``V_x + eps0 exp(-V_x)`` has its minimum ``ln(2 eps0) + 1 > 0`` at ``V_x = ln(eps0)`` for
``eps0 = 0.5``: slip angles are finite for every speed, including reversing.
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True)
def lateral_force(alpha, p):
    """Lateral force of one tyre, F = -D sin(C atan(B a + E (atan(B a) - B a))) [N]."""
    ba = p.b * alpha
    return -p.mu * p.fz * math.sin(p.c * math.atan(ba + p.e * (math.atan(ba) - ba)))


@njit(cache=True)
def slip_angles(vx, vy, omega, delta, p):
    """Front and rear slip angles alpha_f, alpha_r [rad] (eq:GA_model4)."""
    inv = 1.0 / (vx + p.eps0 * math.exp(-vx))
    alpha_f = (vy + p.l_f * omega) * inv - delta
    alpha_r = (vy - p.l_r * omega) * inv
    return alpha_f, alpha_r
