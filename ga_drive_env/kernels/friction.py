"""Plant friction along the road: piecewise linear in s through breakpoints, for kernels.

:func:`road_friction` is the env's one reading of a car's road friction (the plant step
calls it); :func:`ga_drive_env.friction.write_friction` is the one writing.
"""

from __future__ import annotations

from numba import njit

from ga_drive_env.kernels.chs import wrap_s


@njit(cache=True)
def friction_at(base, s_breaks, mu_breaks, length, s):
    """Tyre-road friction [-] at abscissa ``s`` [m] (any lap).

    Args:
        base: friction away from every patch [-].
        s_breaks: (B,) increasing breakpoints in [0, length) [m]; empty for a uniform road.
        mu_breaks: (B,) friction at each breakpoint; the first and last equal ``base``.
        length: lap length [m].
        s: abscissa [m].
    """
    n = s_breaks.shape[0]
    if n == 0:
        return base
    r = wrap_s(s, length)
    if r <= s_breaks[0] or r >= s_breaks[n - 1]:
        return base
    i = 0
    while s_breaks[i + 1] <= r:
        i += 1
    span = s_breaks[i + 1] - s_breaks[i]
    f = (r - s_breaks[i]) / span if span > 0.0 else 1.0
    return mu_breaks[i] + f * (mu_breaks[i + 1] - mu_breaks[i])


@njit(cache=True)
def road_friction(world, i, length, s):
    """Road friction [-] of car ``i`` of a ``kernels.episode.World`` at ``s`` [m] (any lap).

    ``length`` is the lap length [m].
    """
    b = world.n_breaks[i]
    return friction_at(world.mu_base[i], world.mu_s[i, :b], world.mu_values[i, :b], length, s)
