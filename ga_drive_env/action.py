"""Scaling between the env's normalised action in [-1, 1]^2 and physical inputs.

The only place the scaling is written. ``action_mode="rate"`` (default) commands the paper's
inputs ``[d(delta)/dt, d(tau)/dt]``; ``"absolute"`` commands targets ``[delta, tau]`` that the
env tracks through the same rate limits.
"""

from __future__ import annotations

import numpy as np

from ga_drive_env.state import IX_DELTA, IX_TAU
from ga_drive_env.vehicle import VehicleParams

ACTION_MODES = ("rate", "absolute")


def rate_scale(params: VehicleParams) -> np.ndarray:
    """(NU,) physical rate at action +1: [ddelta_max rad/s, dtau_max N m/s]."""
    return np.array([params.ddelta_max, params.dtau_max])


def to_physical(action: np.ndarray, params: VehicleParams) -> np.ndarray:
    """Input rates [rad/s, N m/s] for a normalised rate action (clipped to [-1, 1])."""
    return np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0) * rate_scale(params)


def to_normalised(u: np.ndarray, params: VehicleParams) -> np.ndarray:
    """Normalised rate action for input rates ``u`` [rad/s, N m/s], clipped to [-1, 1]."""
    return np.clip(np.asarray(u, dtype=np.float64) / rate_scale(params), -1.0, 1.0)


def absolute_targets(action: np.ndarray, params: VehicleParams) -> np.ndarray:
    """[delta, tau] targets [rad, N m] for a normalised absolute action.

    -1..1 maps to ``-delta_max..delta_max`` for steering and ``tau_min..tau_max`` for torque.
    """
    a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
    tau = params.tau_min + 0.5 * (a[1] + 1.0) * (params.tau_max - params.tau_min)
    return np.array([a[0] * params.delta_max, tau])


def rates_towards(targets: np.ndarray, delta: float, tau: float, period: float,
                  params: VehicleParams) -> np.ndarray:
    """Rates [rad/s, N m/s] that reach ``targets`` within ``period`` [s], rate limits applied."""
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
