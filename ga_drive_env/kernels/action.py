"""The normalised action as input rates, for kernels (the scaling is documented in action.py)."""

from __future__ import annotations

from numba import njit

MODE_RATE, MODE_ABSOLUTE = 0, 1
"""Kernel codes of the action modes "rate" and "absolute"."""


@njit(cache=True)
def input_rates(a0, a1, mode, delta, tau, period, p, u):
    """Write into ``u`` (NU,) the rates [rad/s, N m/s] that a normalised action commands.

    Args:
        a0: steering component of the action (clipped to [-1, 1]).
        a1: torque component of the action (clipped to [-1, 1]).
        mode: MODE_RATE or MODE_ABSOLUTE.
        delta: current steering angle [rad] (absolute mode).
        tau: current torque [N m] (absolute mode).
        period: control period over which targets are reached [s].
        p: vehicle kernel parameters (bounds).
        u: (NU,) output.
    """
    a0 = min(max(a0, -1.0), 1.0)
    a1 = min(max(a1, -1.0), 1.0)
    if mode == MODE_RATE:
        u[0] = a0 * p.ddelta_max
        u[1] = a1 * p.dtau_max
    else:
        tau_target = p.tau_min + 0.5 * (a1 + 1.0) * (p.tau_max - p.tau_min)
        u[0] = min(max((a0 * p.delta_max - delta) / period, -p.ddelta_max), p.ddelta_max)
        u[1] = min(max((tau_target - tau) / period, -p.dtau_max), p.dtau_max)
