"""Online estimate of the tyre-road friction mu from the measured state (docs/adaptive.md).

The planners' Pacejka tyre is ``F = mu F_z g(alpha)`` with a shape ``g`` that does not depend
on mu (eq:GA_model3). The lateral and yaw equations of eq:GA_model are therefore linear in mu:

    M (dV_y/dt + omega V_x) = mu 2 F_z (g(alpha_r) + g(alpha_f) cos delta)
    J domega/dt             = mu 2 F_z (-g(alpha_r) l_r + g(alpha_f) l_f cos delta)

Integrated over one control period ``[t_0, t_1]`` (``h = t_1 - t_0``), with the trapezoid rule
on the measured states at its two ends, so that no noisy derivative is needed, each gives one
scalar regression ``z_i = mu phi_i``:

    z_lat = V_y1 - V_y0 + h/2 (omega_0 V_x0 + omega_1 V_x1),  phi_lat = h/2 (a_lat,0 + a_lat,1)
    z_yaw = omega_1 - omega_0,                                phi_yaw = h/2 (a_yaw,0 + a_yaw,1)

with ``a_lat = 2 F_z (g_r + g_f cos delta) / M`` and ``a_yaw = 2 F_z (-g_r l_r + g_f l_f
cos delta) / J`` evaluated at each end (slip angles of eq:GA_model4). The inputs enter through
the actuator states delta and tau, measured at both ends; within a period delta moves
linearly under the held steering rate, which the trapezoid integrates exactly.

mu is tracked by a scalar Kalman filter with a random walk (the forgetting that lets it follow
a friction that changes along the road):

    predict:  P <- min(P + q^2 h, P_0)
    update, if the tyres are loaded (u >= u_gate and V_x >= v_gate at both ends), for
    i = lat, yaw in turn:
              S = phi_i^2 P + sigma_i^2,  K = P phi_i / S
              mu <- mu + K (z_i - phi_i mu),  P <- P sigma_i^2 / S
    clamp:    mu in [mu_min, mu_max]

where ``u = mean(|g_f|, |g_r|)`` over both ends is the tyres' utilisation ``|F| / D`` (the
same at every mu for a given slip). On a straight the regressors are near zero and carry
more model error than information, hence the gate. Starting value: the nominal mu
(``PolicyContext.vehicle.mu``, 0.7) with standard deviation ``sqrt(P_0)``.

| symbol  | meaning                                                      | unit       |
|---------|--------------------------------------------------------------|------------|
| g       | F / (mu F_z), Pacejka shape, mu-independent                  | -          |
| z_lat   | lateral velocity change the tyres must explain               | m/s        |
| z_yaw   | yaw-rate change the tyres must explain                       | rad/s      |
| phi_*   | the same per unit mu (regressors)                            | m/s, rad/s |
| u       | mean tyre utilisation |g| over the period                    | -          |
| P       | variance of the estimate                                     | -          |
| q       | random-walk intensity of mu (``mu_drift``)                   | 1/sqrt(s)  |
| sigma_* | noise of z_lat, z_yaw (``lat_noise``, ``yaw_noise``)         | m/s, rad/s |
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from ga_drive_env.checks import check_real
from ga_drive_env.kernels.tire import lateral_force, slip_angles
from ga_drive_env.kernels.vehicle import VehicleKernelParams
from ga_drive_env.state import IX_DELTA, IX_OMEGA, IX_VX, IX_VY, NX
from ga_drive_env.vehicle import VehicleParams

MAX_GAP_PERIODS = 4.0
"""Measurements further apart than this many control periods are not used [-]."""


class EstimatorKernelParams(NamedTuple):
    """Settings of :func:`friction_update`, for kernels (see :class:`FrictionEstimatorConfig`)."""

    var_max: float
    mu_min: float
    mu_max: float
    drift_var: float
    lat_var: float
    yaw_var: float
    load_gate: float
    gate_speed: float


@dataclass(frozen=True)
class FrictionEstimatorConfig:
    """Settings of the friction estimator (module docstring; values in docs/adaptive.md)."""

    mu_std_initial: float = 0.3
    """Standard deviation sqrt(P_0) of the starting estimate, and the cap on it [-]."""
    mu_min: float = 0.1
    """Lowest estimate [-] (ice is about 0.1)."""
    mu_max: float = 1.2
    """Highest estimate [-] (dry asphalt with sticky tyres)."""
    mu_drift: float = 0.05
    """Random-walk intensity q of mu: its standard deviation grows by q sqrt(t) [1/sqrt(s)]."""
    lat_noise: float = 0.04
    """Standard deviation sigma_lat of the lateral equation's error [m/s]."""
    yaw_noise: float = 0.01
    """Standard deviation sigma_yaw of the yaw equation's error [rad/s]."""
    load_gate: float = 0.2
    """Tyre utilisation |F| / D (mean of front and rear) below which no update is made [-]."""
    gate_speed: float = 2.0
    """Speed below which no update is made [m/s] (slip angles are regularised near rest)."""
    freeze_estimate: bool = False
    """Keep the estimate at the nominal mu (the planner then is the non-adaptive one)."""

    def __post_init__(self) -> None:
        owner = type(self).__name__
        check_real(owner, "mu_std_initial", self.mu_std_initial, 0.0, low_open=True)
        check_real(owner, "mu_min", self.mu_min, 0.0, low_open=True)
        check_real(owner, "mu_max", self.mu_max, self.mu_min, low_open=True)
        check_real(owner, "mu_drift", self.mu_drift, 0.0)
        check_real(owner, "lat_noise", self.lat_noise, 0.0, low_open=True)
        check_real(owner, "yaw_noise", self.yaw_noise, 0.0, low_open=True)
        check_real(owner, "load_gate", self.load_gate, 0.0, 1.0)
        check_real(owner, "gate_speed", self.gate_speed, 0.0)
        if not isinstance(self.freeze_estimate, (bool, np.bool_)):
            raise ValueError(f"{owner}.freeze_estimate must be a bool, "
                             f"got {self.freeze_estimate!r}")

    def estimator_config(self) -> FrictionEstimatorConfig:
        """These settings alone (a subclass that adds planner fields drops them)."""
        return FrictionEstimatorConfig(
            mu_std_initial=self.mu_std_initial, mu_min=self.mu_min, mu_max=self.mu_max,
            mu_drift=self.mu_drift, lat_noise=self.lat_noise, yaw_noise=self.yaw_noise,
            load_gate=self.load_gate, gate_speed=self.gate_speed,
            freeze_estimate=self.freeze_estimate)

    def estimator_kernel(self) -> EstimatorKernelParams:
        """The settings as the NamedTuple :func:`friction_update` takes."""
        return EstimatorKernelParams(
            var_max=self.mu_std_initial ** 2, mu_min=self.mu_min, mu_max=self.mu_max,
            drift_var=self.mu_drift ** 2, lat_var=self.lat_noise ** 2,
            yaw_var=self.yaw_noise ** 2, load_gate=self.load_gate, gate_speed=self.gate_speed)


@njit(cache=True)
def _per_unit_friction(x, p):
    """``(a_lat [m/s^2], a_yaw [rad/s^2], u [-])`` per unit mu at state ``x``; ``p.mu`` = 1."""
    delta = x[IX_DELTA]
    alpha_f, alpha_r = slip_angles(x[IX_VX], x[IX_VY], x[IX_OMEGA], delta, p)
    f_f = lateral_force(alpha_f, p)  # one tyre, mu = 1 [N]
    f_r = lateral_force(alpha_r, p)
    c_d = math.cos(delta)
    a_lat = 2.0 * (f_r + f_f * c_d) / p.m  # eq:GA_model, V_y line
    a_yaw = 2.0 * (-f_r * p.l_r + f_f * p.l_f * c_d) / p.j  # eq:GA_model, omega line
    return a_lat, a_yaw, 0.5 * (abs(f_f) + abs(f_r)) / p.fz


@njit(cache=True)
def friction_regressors(x0, x1, h, p):
    """The two regressions ``z = mu phi`` of one control period (module docstring).

    Args:
        x0: (NX,) measured state at the start of the period.
        x1: (NX,) measured state at its end.
        h: length of the period [s].
        p: vehicle kernel parameters with ``mu = 1``
            (:class:`ga_drive_env.vehicle.VehicleKernelParams`).

    Returns:
        ``(z_lat [m/s], phi_lat [m/s], z_yaw [rad/s], phi_yaw [rad/s], u [-])``, ``u`` the
        mean tyre utilisation over both ends.
    """
    lat0, yaw0, u0 = _per_unit_friction(x0, p)
    lat1, yaw1, u1 = _per_unit_friction(x1, p)
    z_lat = (x1[IX_VY] - x0[IX_VY]
             + 0.5 * h * (x0[IX_OMEGA] * x0[IX_VX] + x1[IX_OMEGA] * x1[IX_VX]))
    z_yaw = x1[IX_OMEGA] - x0[IX_OMEGA]
    return z_lat, 0.5 * h * (lat0 + lat1), z_yaw, 0.5 * h * (yaw0 + yaw1), 0.5 * (u0 + u1)


@njit(cache=True)
def _kalman(mu, var, z, phi, noise_var):
    """Scalar Kalman update of ``mu`` with ``z = mu phi + noise``; returns ``(mu, var)``."""
    s = phi * phi * var + noise_var
    gain = var * phi / s
    return mu + gain * (z - phi * mu), var * noise_var / s


@njit(cache=True)
def friction_update(x0, x1, h, mu, var, p, e):
    """One period of the filter: predict, update if the tyres are loaded, clamp.

    Args:
        x0: (NX,) measured state at the start of the period.
        x1: (NX,) measured state at its end.
        h: length of the period [s].
        mu: estimate before the period [-].
        var: its variance [-].
        p: vehicle kernel parameters with ``mu = 1``.
        e: :class:`EstimatorKernelParams`.

    Returns:
        ``(mu, var, loaded)``: the new estimate, its variance, and whether it was updated.
    """
    var = min(var + e.drift_var * h, e.var_max)
    z_lat, phi_lat, z_yaw, phi_yaw, load = friction_regressors(x0, x1, h, p)
    loaded = ((load >= e.load_gate) & (min(x0[IX_VX], x1[IX_VX]) >= e.gate_speed)
              & math.isfinite(z_lat + phi_lat + z_yaw + phi_yaw))
    if loaded:
        mu, var = _kalman(mu, var, z_lat, phi_lat, e.lat_var)
        mu, var = _kalman(mu, var, z_yaw, phi_yaw, e.yaw_var)
        mu = min(max(mu, e.mu_min), e.mu_max)
    return mu, var, loaded


def unit_friction(p: VehicleKernelParams) -> VehicleKernelParams:
    """``p`` with ``mu = 1``: forces per unit friction, as :func:`friction_regressors` takes."""
    return p._replace(mu=1.0)


class FrictionEstimator:
    """The filter of the module docstring, fed one measured state per control period.

    Uses the nominal vehicle's parameters only (``PolicyContext.vehicle``); its mu is the
    starting estimate.
    """

    def __init__(self, vehicle: VehicleParams, config: FrictionEstimatorConfig | None = None,
                 dt: float = 0.05) -> None:
        self.config = (config if config is not None else FrictionEstimatorConfig())
        self.mu_nominal = float(vehicle.mu)
        if not self.config.mu_min <= self.mu_nominal <= self.config.mu_max:
            raise ValueError(f"nominal mu {self.mu_nominal} is outside "
                             f"[{self.config.mu_min}, {self.config.mu_max}]")
        self.dt = float(dt)
        self._p = unit_friction(vehicle.kernel())
        self._e = self.config.estimator_kernel()
        self.reset()

    def reset(self) -> None:
        """Back to the nominal mu with the starting variance; forget the last measurement."""
        self.mu = self.mu_nominal
        self.var = self.config.mu_std_initial ** 2
        self.loaded = False
        self.n_updates = 0
        self._x: np.ndarray | None = None
        self._t: float | None = None

    @property
    def std(self) -> float:
        """Standard deviation of the estimate [-]."""
        return math.sqrt(self.var)

    def observe(self, state: np.ndarray, time: float | None = None) -> float:
        """Take the state measured now and return the estimate [-].

        Args:
            state: (NX,) measured state.
            time: its time [s]; None: one control period after the previous one.
        """
        x = np.ascontiguousarray(state, dtype=np.float64)
        if x.shape != (NX,):
            raise ValueError(f"state must have shape ({NX},), got {x.shape}")
        t = (self._t + self.dt if self._t is not None else 0.0) if time is None else float(time)
        self.loaded = False
        if not np.all(np.isfinite(x)):
            self._x = None
            return self.mu
        if self._x is not None and not self.config.freeze_estimate:
            h = t - self._t
            if 0.0 < h <= MAX_GAP_PERIODS * self.dt:
                mu, var, loaded = friction_update(self._x, x, h, self.mu, self.var, self._p,
                                                  self._e)
                self.mu, self.var, self.loaded = float(mu), float(var), bool(loaded)
                self.n_updates += int(loaded)
        self._x, self._t = x.copy(), t
        return self.mu

    def diagnostics(self) -> dict[str, float]:
        """``mu_hat``, ``mu_std``, ``mu_loaded`` (1 if this period updated it), ``mu_updates``."""
        return {"mu_hat": self.mu, "mu_std": self.std, "mu_loaded": float(self.loaded),
                "mu_updates": float(self.n_updates)}


def settling_time(t: np.ndarray, mu_hat: np.ndarray, loaded: np.ndarray, mu_true: float,
                  tol: float = 0.05) -> float:
    """Time from the first loaded period until the estimate stays within ``tol`` of ``mu_true``.

    Args:
        t: (T,) time of each estimate [s].
        mu_hat: (T,) estimates [-].
        loaded: (T,) whether each period updated the estimate.
        mu_true: the plant's friction [-].
        tol: band [-].

    Returns:
        Seconds [s]; NaN if the tyres were never loaded or the estimate ends outside the band.
    """
    mu_hat = np.asarray(mu_hat, dtype=np.float64)
    loaded = np.asarray(loaded, dtype=bool)
    if not loaded.any():
        return math.nan
    first = int(np.argmax(loaded))
    outside = np.flatnonzero(np.abs(mu_hat[first:] - mu_true) > tol)
    if outside.size == 0:
        return 0.0
    last = first + int(outside[-1])
    if last == len(mu_hat) - 1:
        return math.nan
    return float(t[last + 1] - t[first])
