"""Per-episode metrics of the evaluation (CSV columns documented in the README).

:data:`METRICS` is the one table of them: each :class:`Metric` names its column, unit,
meaning, table format and computation, and the CSV header (:data:`METRIC_COLUMNS`), the
summary tables and the results documents are derived from it, so a new metric is one entry.
Every function takes plain arrays of one episode, so tests can feed hand-made trajectories.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ga_drive_env.kernels.chs import heading_curvature
from ga_drive_env.kernels.friction import friction_at
from ga_drive_env.kernels.vehicle import derivatives, with_friction
from ga_drive_env.state import IX_OMEGA, IX_S, IX_VX, IX_VY, IX_Y, NX

NO_PATCHES = (np.empty(0), np.empty(0))
"""Friction breakpoints of a uniform road (``FrictionProfile.breakpoints`` without patches)."""


def body_accelerations(states: np.ndarray, inputs: np.ndarray, track, vehicle_kernel,
                       friction_breaks: tuple[np.ndarray, np.ndarray] = NO_PATCHES
                       ) -> np.ndarray:
    """(T, 2) body-frame accelerations [a_x, a_y] [m/s^2] at each recorded state.

    ``a_x = dV_x/dt - omega V_y`` and ``a_y = dV_y/dt + omega V_x``, with the derivatives taken
    from the plant's model (eq:GA_model) at the state and the input applied from it, on the
    friction the plant drives on there: ``vehicle_kernel.mu`` away from the patches whose
    breakpoints ``(s [m], mu [-])`` are ``friction_breaks`` (the plant's own rule,
    ``kernels/friction.py``).
    """
    s_breaks, mu_breaks = friction_breaks
    out = np.empty((len(inputs), 2))
    dx = np.empty(NX)
    for k in range(len(inputs)):
        x = states[k]
        theta_c, kappa = heading_curvature(track, x[IX_S])
        mu = friction_at(vehicle_kernel.mu, s_breaks, mu_breaks, track.length, x[IX_S])
        derivatives(x, inputs[k], theta_c, kappa, with_friction(vehicle_kernel, mu), dx)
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


def time_beyond(y: np.ndarray, low, high, dt: float) -> float:
    """Time [s] with the lateral offset outside [low, high], counting each sample as dt.

    ``low`` and ``high`` are numbers, or arrays like ``y`` (bounds that vary along the road).
    """
    y = np.asarray(y)
    return float(np.count_nonzero((y < low) | (y > high)) * dt)


WARM_UP_PLANS = 1
"""Plans at the start of an episode left out of the plan-time statistics: the first one
includes what is done once (numba compilation or loading its cache in a fresh process, the
first plan without a warm start), which would set the max and lift the mean of a steady
policy; it is reported apart as ``first_plan_ms``."""


def plan_time_stats(plan_times: np.ndarray, period: float) -> dict[str, float]:
    """The first plan's compute time [ms], and the statistics of the steady plans after it.

    Mean, 95th percentile and max [ms] of the compute time per step after the first
    :data:`WARM_UP_PLANS`, and the real-time factor, their mean over the control period
    ``period`` [s]: below 1 the policy keeps up with 20 Hz on this machine. NaN where there
    is no such plan.
    """
    t = np.asarray(plan_times, dtype=np.float64)
    steady = t[WARM_UP_PLANS:]
    stats = {"first_plan_ms": float(t[0] * 1e3) if t.size else math.nan}
    if not steady.size:
        return stats | {"plan_time_mean_ms": math.nan, "plan_time_p95_ms": math.nan,
                        "plan_time_max_ms": math.nan, "real_time_factor": math.nan}
    return stats | {
        "plan_time_mean_ms": float(steady.mean() * 1e3),
        "plan_time_p95_ms": float(np.percentile(steady, 95) * 1e3),
        "plan_time_max_ms": float(steady.max() * 1e3),
        "real_time_factor": float(steady.mean() / period),
    }


@dataclass(frozen=True, eq=False)
class EpisodeData:
    """What the metrics of one episode are computed from (see :func:`episode_metrics`)."""

    states: np.ndarray
    """(T + 1, NX) plant states, from reset to the end."""
    inputs: np.ndarray
    """(T, NU) applied input rates [rad/s, N m/s]."""
    clearances: np.ndarray
    """(T + 1, K) accurate ego-obstacle gaps [m]."""
    plan_times: np.ndarray
    """(T,) policy compute time per step [s]."""
    stage_costs: np.ndarray
    """(T,) paper stage cost times dt of each step [-]."""
    termination: str
    """Why the episode ended."""
    v_ref: float
    """Reference speed [m/s]."""
    dt: float
    """Control period [s]."""
    y_bounds: tuple
    """The planner's lateral bounds (b_yl, b_yh) [m]: numbers, or (T + 1,) arrays at each state
    (a road of varying width: ``Track.bounds`` at the states' s)."""
    track: object
    """The track table (for the model's accelerations)."""
    vehicle_kernel: object
    """Plant vehicle kernel parameters, with the road's friction away from the patches."""
    friction_breaks: tuple[np.ndarray, np.ndarray] = NO_PATCHES
    """Breakpoints ``(s [m], mu [-])`` of the plant's friction patches (none: uniform)."""

    @property
    def bounds_after_reset(self) -> tuple[np.ndarray, np.ndarray]:
        """(b_yl, b_yh) at each state after the reset, (T,) each [m]."""
        n = len(self.states)
        low, high = (np.broadcast_to(np.asarray(b, dtype=float), (n,))[1:]
                     for b in self.y_bounds)
        return low, high

    @property
    def steps(self) -> int:
        """Control steps T."""
        return len(self.inputs)

    @property
    def duration(self) -> float:
        """Episode time [s]."""
        return self.steps * self.dt

    @property
    def completed(self) -> bool:
        """The lap was driven."""
        return self.termination == "lap_complete"

    @property
    def vx(self) -> np.ndarray:
        """(T,) V_x after each step [m/s]."""
        return self.states[1:, IX_VX]

    @cached_property
    def accelerations(self) -> np.ndarray:
        """(T, 2) body-frame accelerations (:func:`body_accelerations`) [m/s^2]."""
        return body_accelerations(self.states, self.inputs, self.track, self.vehicle_kernel,
                                  self.friction_breaks)

    @cached_property
    def plan_time_summary(self) -> dict[str, float]:
        """:func:`plan_time_stats` of the episode."""
        return plan_time_stats(self.plan_times, self.dt)


@dataclass(frozen=True)
class Metric:
    """One column of the metrics: CSV, metrics.json and (if ``header``) the summary table."""

    name: str
    """Column name and metrics.json key; the suffix names the unit (``_s``, ``_mps``)."""
    unit: str
    """Unit, "-" for none."""
    description: str
    """What it measures, for readers of the CSV."""
    fmt: str = "{}"
    """Format of a table cell (``str.format``)."""
    header: str | None = None
    """Header in the summary table; None: not in it."""
    compute: Callable[[EpisodeData], float | bool | str] | None = None
    """The value from an episode's data; None: a column of the episode's configuration, set by
    ``planners.evaluation.episode.run_episode`` from its ``EpisodeSpec``."""


def _plan_time(key: str) -> Callable[[EpisodeData], float]:
    return lambda e: e.plan_time_summary[key]


METRICS: tuple[Metric, ...] = (
    Metric("policy", "-", "policy name", header="policy"),
    Metric("scenario", "-", "scenario name", header="scenario"),
    Metric("track", "-", "track name or CSV path"),
    Metric("v_ref", "m/s", "reference speed", "{:g}", "v_ref"),
    Metric("mu", "-", "plant friction", "{:g}", "mu"),
    Metric("seed", "-", "seed of env and policy", header="seed"),
    Metric("completed", "-", "lap driven", header="done", compute=lambda e: e.completed),
    Metric("termination", "-", "why the episode ended", header="end",
           compute=lambda e: e.termination),
    Metric("lap_time_s", "s", "time to complete the lap, missing (NaN) when not completed",
           "{:.1f}", "lap [s]", lambda e: e.duration if e.completed else math.nan),
    Metric("mean_speed_mps", "m/s", "mean V_x", "{:.2f}", "v mean",
           lambda e: float(e.vx.mean()) if e.steps else math.nan),
    Metric("rms_speed_error_mps", "m/s", "RMS of V_x - v_ref", "{:.2f}",
           compute=lambda e: rms(e.vx - e.v_ref)),
    Metric("max_abs_y_m", "m", "largest abs(y)", "{:.2f}", "max|y| [m]",
           lambda e: float(np.abs(e.states[:, IX_Y]).max())),
    Metric("time_beyond_bound_s", "s", "time outside the planner's lateral bounds", "{:.2f}",
           "t>bound [s]",
           lambda e: time_beyond(e.states[1:, IX_Y], *e.bounds_after_reset, e.dt)),
    Metric("min_clearance_m", "m", "smallest exact gap to any obstacle, inf without obstacles",
           "{:.2f}", "clear [m]",
           lambda e: float(e.clearances.min()) if e.clearances.size else math.inf),
    Metric("collided", "-", "a collision ended the episode",
           compute=lambda e: e.termination == "collision"),
    Metric("rms_lat_accel_mps2", "m/s^2", "RMS lateral acceleration", "{:.2f}", "a_y rms",
           lambda e: rms(e.accelerations[:, 1])),
    Metric("rms_jerk_mps3", "m/s^3", "RMS jerk norm", "{:.2f}",
           compute=lambda e: rms_jerk(e.accelerations, e.dt)),
    Metric("max_steer_rate_radps", "rad/s", "largest abs(d(delta)/dt) applied", "{:.2f}",
           compute=lambda e: float(np.abs(e.inputs[:, 0]).max()) if e.steps else math.nan),
    Metric("closed_loop_cost", "-", "sum of the paper's stage cost times dt, GA-MPC's weights",
           "{:.1f}", "cost", lambda e: float(np.sum(e.stage_costs))),
    Metric("plan_time_mean_ms", "ms", "mean policy compute time per step after the first",
           "{:.2f}", "plan [ms]", _plan_time("plan_time_mean_ms")),
    Metric("plan_time_p95_ms", "ms", "95th percentile of the compute time per step after the "
           "first", "{:.2f}", compute=_plan_time("plan_time_p95_ms")),
    Metric("plan_time_max_ms", "ms", "largest compute time per step after the first", "{:.2f}",
           compute=_plan_time("plan_time_max_ms")),
    Metric("real_time_factor", "-", "mean compute time after the first step / control period "
           "(below 1: real time)", "{:.3f}", compute=_plan_time("real_time_factor")),
    Metric("progress_m", "m", "distance along the road", "{:.1f}",
           compute=lambda e: float(e.states[-1, IX_S] - e.states[0, IX_S])),
    Metric("duration_s", "s", "episode time", "{:.2f}", compute=lambda e: e.duration),
    Metric("steps", "-", "control steps", compute=lambda e: e.steps),
    Metric("first_plan_ms", "ms", "compute time of the first step (compilation, warm-up), "
           "left out of the plan_time columns", "{:.2f}", compute=_plan_time("first_plan_ms")),
)
"""Every metric column, in CSV order (the README documents each); a new column is appended,
so that files written before it keep their columns' positions."""

TIMING_COLUMNS = ("plan_time_mean_ms", "plan_time_p95_ms", "plan_time_max_ms", "real_time_factor",
                  "first_plan_ms")
"""The columns of wall-clock compute time: they depend on the machine and its load, so two
runs of the same episode agree on every column but these."""

METRIC_COLUMNS = tuple(m.name for m in METRICS)
"""Stable CSV column order (the names of :data:`METRICS`)."""
SUITE_METRICS: tuple[Metric, ...] = (
    Metric("suite", "-", "benchmark suite (ga_drive_env/data/suites.json)", header="suite"),
    Metric("episode", "-", "episode of the suite: the same index is the same road and traffic "
           "for every policy", header="episode"),
    *METRICS,
    Metric("road", "-", "the episode's road (a track name)"),
    Metric("layout", "-", "parked, slow and oncoming cars and friction patches of the episode"),
    Metric("closest_obstacle", "-", "obstacle of the smallest clearance, empty without any"),
    Metric("end_in_turn", "-", "the episode ended inside a turn of the road"),
)
"""The columns of a suite run: :data:`METRICS` and the suite's episode and its layout
(``planners.evaluation.episode.layout_columns``)."""


def episode_metrics(*, states: np.ndarray, inputs: np.ndarray, clearances: np.ndarray,
                    plan_times: np.ndarray, stage_costs: np.ndarray, termination: str,
                    v_ref: float, dt: float, y_bounds: tuple, track,
                    vehicle_kernel,
                    friction_breaks: tuple[np.ndarray, np.ndarray] = NO_PATCHES,
                    table: Sequence[Metric] = METRICS) -> dict[str, float | bool | str]:
    """Metrics of one episode: every computed column of ``table``, in its order.

    Args:
        states: (T + 1, NX) plant states, from reset to the end.
        inputs: (T, NU) applied input rates [rad/s, N m/s].
        clearances: (T + 1, K) accurate ego-obstacle gaps [m].
        plan_times: (T,) policy compute time per step [s].
        stage_costs: (T,) paper stage cost times dt of each step [-].
        termination: why the episode ended.
        v_ref: reference speed [m/s].
        dt: control period [s].
        y_bounds: the planner's lateral bounds (b_yl, b_yh) [m], numbers or (T + 1,) arrays.
        track: the track table (for the model's accelerations).
        vehicle_kernel: plant vehicle kernel parameters, with the road's friction away from
            the patches (not a planner's nominal car: the comfort columns are the plant's).
        friction_breaks: breakpoints ``(s [m], mu [-])`` of the plant's friction patches.
        table: the metrics to compute (default every one).
    """
    data = EpisodeData(states=states, inputs=inputs, clearances=clearances,
                       plan_times=plan_times, stage_costs=stage_costs, termination=termination,
                       v_ref=v_ref, dt=dt, y_bounds=y_bounds, track=track,
                       vehicle_kernel=vehicle_kernel, friction_breaks=friction_breaks)
    return {m.name: m.compute(data) for m in table if m.compute is not None}
