"""Scaling between the env's normalised action in [-1, 1]^2 and physical inputs.

The only place the scaling is written. ``action_mode="rate"`` (default) commands the paper's
inputs ``[d(delta)/dt, d(tau)/dt]``, +-1 being the rate bounds; ``"absolute"`` commands
``[delta, tau]`` targets (-1..1 over ``-delta_max..delta_max`` and ``tau_min..tau_max``) that
the env reaches through the same rate limits.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ga_drive_env.state import IX_DELTA, IX_TAU
from ga_drive_env.vehicle import VehicleParams

ACTION_MODES = ("rate", "absolute")
MODE_RATE, MODE_ABSOLUTE = 0, 1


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


def rate_scale(params: VehicleParams) -> np.ndarray:
    """(NU,) physical rate at action +1: [ddelta_max rad/s, dtau_max N m/s]."""
    return np.array([params.ddelta_max, params.dtau_max])


def to_normalised(u: np.ndarray, params: VehicleParams) -> np.ndarray:
    """Normalised rate action for input rates ``u`` [rad/s, N m/s], clipped to [-1, 1]."""
    return np.clip(np.asarray(u, dtype=np.float64) / rate_scale(params), -1.0, 1.0)


def rates_towards(targets: np.ndarray, delta: float, tau: float, period: float,
                  params: VehicleParams) -> np.ndarray:
    """Rates [rad/s, N m/s] that reach [delta, tau] ``targets`` within ``period`` [s]."""
    u = np.array([targets[0] - delta, targets[1] - tau]) / period
    return np.clip(u, -rate_scale(params), rate_scale(params))


def action_for_rates(u: np.ndarray, state: np.ndarray, mode: str, period: float,
                     params: VehicleParams) -> np.ndarray:
    """Normalised action that applies input rates ``u`` [rad/s, N m/s] over one period.

    In ``"rate"`` mode that is ``u`` scaled; in ``"absolute"`` mode it is the [delta, tau]
    target reached after ``period`` [s] at those rates, from the current ``state``.
    """
    if mode == "rate":
        return to_normalised(u, params)
    delta = state[IX_DELTA] + u[0] * period
    tau = state[IX_TAU] + u[1] * period
    tau_norm = 2.0 * (tau - params.tau_min) / (params.tau_max - params.tau_min) - 1.0
    return np.clip(np.array([delta / params.delta_max, tau_norm]), -1.0, 1.0)
