"""Scaling between the env's normalised action in [-1, 1]^2 and physical inputs.

The only place the scaling is written. ``action_mode="rate"`` (default) commands the paper's
inputs ``[d(delta)/dt, d(tau)/dt]``, +-1 being the rate bounds; ``"absolute"`` commands
``[delta, tau]`` targets (-1..1 over ``-delta_max..delta_max`` and ``tau_min..tau_max``) that
the env reaches through the same rate limits.
"""

from __future__ import annotations

import numpy as np

from ga_drive_env.kernels.action import MODE_ABSOLUTE, MODE_RATE, input_rates
from ga_drive_env.state import IX_DELTA, IX_TAU
from ga_drive_env.vehicle import VehicleParams

ACTION_MODES = ("rate", "absolute")
"""Names of the action modes, in the order of their kernel codes MODE_RATE, MODE_ABSOLUTE."""
__all__ = ["ACTION_MODES", "MODE_ABSOLUTE", "MODE_RATE", "action_for_rates", "input_rates",
           "rate_scale", "rates_towards", "to_normalised"]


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
