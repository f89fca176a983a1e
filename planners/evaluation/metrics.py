"""Per-episode metrics of the evaluation (CSV columns documented in the README).

Every function takes plain arrays of one episode, so tests can feed hand-made trajectories.
"""

from __future__ import annotations

import math

import numpy as np

from ga_drive_env.kernels.chs import heading_curvature
from ga_drive_env.kernels.vehicle import derivatives
from ga_drive_env.state import IX_OMEGA, IX_VX, IX_VY, IX_Y, NX

METRIC_COLUMNS = (
    "policy", "scenario", "track", "v_ref", "mu", "seed", "completed", "termination",
    "lap_time_s", "mean_speed_mps", "rms_speed_error_mps", "max_abs_y_m", "time_beyond_bound_s",
    "min_clearance_m", "collided", "rms_lat_accel_mps2", "rms_jerk_mps3", "max_steer_rate_radps",
    "closed_loop_cost", "plan_time_mean_ms", "plan_time_p95_ms", "plan_time_max_ms",
    "real_time_factor", "progress_m", "duration_s", "steps",
)
"""Stable CSV column order; the first 23 are the documented contract, more may follow."""


def body_accelerations(states: np.ndarray, inputs: np.ndarray, track, vehicle_kernel
                       ) -> np.ndarray:
    """(T, 2) body-frame accelerations [a_x, a_y] [m/s^2] at each recorded state.

    ``a_x = dV_x/dt - omega V_y`` and ``a_y = dV_y/dt + omega V_x``, with the derivatives taken
    from the model (eq:GA_model) at the state and the input applied from it.
    """
    out = np.empty((len(inputs), 2))
    dx = np.empty(NX)
    for k in range(len(inputs)):
        x = states[k]
        theta_c, kappa = heading_curvature(track, x[0])
        derivatives(x, inputs[k], theta_c, kappa, vehicle_kernel, dx)
        out[k, 0] = dx[IX_VX] - x[IX_OMEGA] * x[IX_VY]
        out[k, 1] = dx[IX_VY] + x[IX_OMEGA] * x[IX_VX]
    return out


def rms(values: np.ndarray) -> float:
    """Root mean square, NaN for an empty array."""
    values = np.asarray(values, dtype=np.float64)
    return float(np.sqrt(np.mean(values**2))) if values.size else math.nan


def rms_jerk(accelerations: np.ndarray, dt: float) -> float:
    """RMS of the norm of the finite-difference jerk of (T, 2) accelerations [m/s^3]."""
    if len(accelerations) < 2:
        return math.nan
    jerk = np.diff(accelerations, axis=0) / dt
    return rms(np.linalg.norm(jerk, axis=1))


def time_beyond(y: np.ndarray, low: float, high: float, dt: float) -> float:
    """Time [s] with the lateral offset outside [low, high], counting each sample as dt."""
    y = np.asarray(y)
    return float(np.count_nonzero((y < low) | (y > high)) * dt)


def plan_time_stats(plan_times: np.ndarray, period: float) -> dict[str, float]:
    """Mean, 95th percentile and max of the per-step compute time [ms], and the real-time factor.

    The real-time factor is the mean compute time over the control period: below 1 the policy
    keeps up with 20 Hz on this machine.
    """
    t = np.asarray(plan_times, dtype=np.float64)
    if not t.size:
        return {"plan_time_mean_ms": math.nan, "plan_time_p95_ms": math.nan,
                "plan_time_max_ms": math.nan, "real_time_factor": math.nan}
    return {
        "plan_time_mean_ms": float(t.mean() * 1e3),
        "plan_time_p95_ms": float(np.percentile(t, 95) * 1e3),
        "plan_time_max_ms": float(t.max() * 1e3),
        "real_time_factor": float(t.mean() / period),
    }


def episode_metrics(*, states: np.ndarray, inputs: np.ndarray, clearances: np.ndarray,
                    plan_times: np.ndarray, stage_costs: np.ndarray, termination: str,
                    v_ref: float, dt: float, y_bounds: tuple[float, float], track,
                    vehicle_kernel) -> dict[str, float | bool | str]:
    """Metrics of one episode (the numeric columns of :data:`METRIC_COLUMNS`).

    Args:
        states: (T + 1, NX) plant states, from reset to the end.
        inputs: (T, NU) applied input rates [rad/s, N m/s].
        clearances: (T + 1, K) accurate ego-obstacle gaps [m].
        plan_times: (T,) policy compute time per step [s].
        stage_costs: (T,) paper stage cost times dt of each step [-].
        termination: why the episode ended.
        v_ref: reference speed [m/s].
        dt: control period [s].
        y_bounds: the planner's lateral bounds (b_yl, b_yh) [m].
        track: the track table (for the model's accelerations).
        vehicle_kernel: plant vehicle kernel parameters.
    """
    steps = len(inputs)
    vx = states[1:, IX_VX]
    acc = body_accelerations(states, inputs, track, vehicle_kernel)
    completed = termination == "lap_complete"
    duration = steps * dt
    min_clearance = float(clearances.min()) if clearances.size else math.inf
    return {
        "completed": completed,
        "termination": termination,
        "lap_time_s": duration if completed else math.nan,
        "mean_speed_mps": float(vx.mean()) if steps else math.nan,
        "rms_speed_error_mps": rms(vx - v_ref),
        "max_abs_y_m": float(np.abs(states[:, IX_Y]).max()),
        "time_beyond_bound_s": time_beyond(states[1:, IX_Y], *y_bounds, dt),
        "min_clearance_m": min_clearance,
        "collided": termination == "collision",
        "rms_lat_accel_mps2": rms(acc[:, 1]),
        "rms_jerk_mps3": rms_jerk(acc, dt),
        "max_steer_rate_radps": float(np.abs(inputs[:, 0]).max()) if steps else math.nan,
        "closed_loop_cost": float(np.sum(stage_costs)),
        **plan_time_stats(plan_times, dt),
        "progress_m": float(states[-1, 0] - states[0, 0]),
        "duration_s": duration,
        "steps": steps,
    }
