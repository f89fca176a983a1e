"""Our policies on highway-env's racetrack: episodes, seed sweeps, tables and the top view.

An episode is an :class:`~planners.evaluation.episode.EpisodeSpec` whose ``bridge`` names the
scene: :func:`~planners.evaluation.episode.run_spec` builds its
:class:`~ga_drive_env.highway.env.HighwayBridgeEnv`, runs the same loop and the same
:func:`planners.evaluation.metrics.episode_metrics`, and adds five columns of its own
(``HIGHWAY_COLUMNS``, :func:`~planners.evaluation.episode.bridge_metrics`); a
:class:`HighwayEvalConfig` is run by :func:`~planners.evaluation.episode.evaluate`, as an
:class:`~planners.evaluation.episode.EvalConfig` is. An episode has *survived* when it drives
highway-env's whole ``duration`` (300 s on the racetrack) without a collision or leaving the
road: it ends on the time limit, as no lap ends it. Collisions are highway-env's
(rectangles, ``crashed``); clearances are our accurate gaps between the ellipses standing
for the 5 m x 2 m cars (``BridgeConfig.ellipse``, circumscribed by default); the body
accelerations in the metrics are our model's at the translated states (highway-env's
kinematic car has none of its own to report).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ga_drive_env.highway.bridge import (
    ENV_PREFIX,
    HIGHWAY_LENGTH,
    HIGHWAY_WIDTH,
    BridgeConfig,
    body_ellipse,
)
from ga_drive_env.highway.track import racetrack_track
from ga_drive_env.kernels.obstacles import IO_A, IO_B, IO_S, IO_THETA, IO_VS, IO_VY, IO_Y
from ga_drive_env.render import ellipse_outline
from ga_drive_env.state import IX_PSI, IX_S, IX_Y
from ga_drive_env.tracks.track import Track
from planners.errors import ConfigError
from planners.evaluation.episode import (
    EpisodeResult,
    EpisodeSpec,
    bridge_spec,
    check_policies,
    check_seeds,
    check_workers,
)
from planners.evaluation.report import markdown_table, portable
from planners.extras import missing_extra

HIGHWAY_COLUMNS = ("highway_off_road_steps", "highway_step_ms", "laps", "off_road", "survived")
"""Columns added to the metrics: steps where highway-env's own ``on_road`` is False, mean
highway-env step time [ms], laps driven [-], whether the CoG left the road, whether the whole
duration was driven."""
EPISODE_COLUMNS = (
    ("policy", "policy", "{}"), ("seed", "seed", "{}"), ("termination", "end", "{}"),
    ("duration_s", "t [s]", "{:.1f}"), ("progress_m", "progress [m]", "{:.0f}"),
    ("laps", "laps", "{:.2f}"), ("mean_speed_mps", "v mean", "{:.2f}"),
    ("max_abs_y_m", "max abs y [m]", "{:.2f}"),
    ("time_beyond_bound_s", "t beyond bound [s]", "{:.2f}"),
    ("min_clearance_m", "clear [m]", "{:.2f}"),
    ("highway_off_road_steps", "hw off-road steps", "{}"),
    ("plan_time_mean_ms", "policy [ms]", "{:.2f}"), ("plan_time_p95_ms", "p95 [ms]", "{:.2f}"),
    ("highway_step_ms", "hw step [ms]", "{:.2f}"),
)
"""(metric key, header, format) of the per-episode table."""


def highway_env_id(env: str) -> str:
    """``"highway:racetrack-v1"`` -> ``"racetrack-v1"``; ValueError for anything else."""
    if not env.startswith(ENV_PREFIX) or not env[len(ENV_PREFIX):]:
        raise ValueError(f"env must be 'urban' or '{ENV_PREFIX}<highway-env id>', got {env!r}")
    return env[len(ENV_PREFIX):]


@dataclass(frozen=True)
class HighwayEvalConfig:
    """Policies x seeds on one highway-env scene."""

    policies: tuple[str, ...] = ("ga-mpc",)
    """Policy names (see :func:`planners.registry.policy_names`)."""
    seeds: tuple[int, ...] = (0,)
    """Seeds; each seeds highway-env's reset and the policy."""
    bridge: BridgeConfig = field(default_factory=BridgeConfig)
    """The scene and how it is driven."""
    workers: int = 1
    """Processes for the sweep (1: in this process)."""
    record_plans: bool = True
    """Keep the planned horizons of each policy's first-seed episode (for the figure)."""

    def __post_init__(self) -> None:
        """Check every field before any episode (ConfigError naming it)."""
        owner = "HighwayEvalConfig"
        check_policies(owner, self.policies)
        check_seeds(owner, self.seeds)
        check_workers(owner, self.workers)
        missing = missing_extra("highway", "a highway-env scene")
        if missing:
            raise ConfigError(owner, "bridge", missing, refused=True)

    def episodes(self) -> list[EpisodeSpec]:
        """Every episode, policy-major, in a fixed order."""
        return [bridge_spec(p, s, self.bridge) for p in self.policies for s in self.seeds]

    def records_plans(self, spec: EpisodeSpec) -> bool:
        """Plans are kept for each policy's first-seed episode (its top view), when asked."""
        return self.record_plans and spec.seed == self.seeds[0]


def policy_summary(results: Sequence[EpisodeResult]) -> list[dict]:
    """One row per policy: episode counts of each outcome and means over its episodes."""
    rows = []
    for policy in dict.fromkeys(r.spec.policy for r in results):
        ms = [r.metrics for r in results if r.spec.policy == policy]
        progress = np.array([m["progress_m"] for m in ms])
        rows.append({
            "policy": policy, "episodes": len(ms),
            "survived": sum(m["survived"] for m in ms),
            "collisions": sum(m["collided"] for m in ms),
            "off_road": sum(m["off_road"] for m in ms),
            "highway_off_road": sum(m["highway_off_road_steps"] > 0 for m in ms),
            "progress_m": float(progress.mean()), "progress_sd_m": float(progress.std()),
            "laps": float(np.mean([m["laps"] for m in ms])),
            "min_clearance_m": float(min(m["min_clearance_m"] for m in ms)),
            "max_abs_y_m": float(max(m["max_abs_y_m"] for m in ms)),
            "plan_time_mean_ms": float(np.mean([m["plan_time_mean_ms"] for m in ms])),
            "plan_time_p95_ms": float(np.mean([m["plan_time_p95_ms"] for m in ms])),
            "highway_step_ms": float(np.mean([m["highway_step_ms"] for m in ms])),
        })
    return rows


SUMMARY_COLUMNS = (
    ("policy", "policy", "{}"), ("episodes", "episodes", "{}"),
    ("survived", "survived", "{}"), ("collisions", "collisions", "{}"),
    ("off_road", "off road", "{}"), ("highway_off_road", "hw on_road False", "{}"),
    ("progress_m", "progress [m]", "{:.0f}"), ("progress_sd_m", "sd [m]", "{:.0f}"),
    ("laps", "laps", "{:.2f}"), ("min_clearance_m", "min clear [m]", "{:.2f}"),
    ("max_abs_y_m", "max abs y [m]", "{:.2f}"), ("plan_time_mean_ms", "policy [ms/step]", "{:.2f}"),
    ("plan_time_p95_ms", "p95 [ms]", "{:.2f}"), ("highway_step_ms", "hw step [ms]", "{:.2f}"),
)
"""(key, header, format) of :func:`policy_summary`'s table."""


def policy_table(results: Sequence[EpisodeResult]) -> str:
    """Markdown table of :func:`policy_summary`."""
    return markdown_table(policy_summary(results), SUMMARY_COLUMNS)


def summary_markdown(results: Sequence[EpisodeResult], title: str) -> str:
    """Markdown: the per-policy table, then every episode."""
    return (f"# {title}\n\n## Per policy\n\n{policy_table(results)}\n\n"
            f"## Per episode\n\n{markdown_table([r.metrics for r in results], EPISODE_COLUMNS)}\n")


def _box(ax, x: float, y: float, heading: float, length: float, width: float, colour: str
         ) -> None:
    c, s = math.cos(heading), math.sin(heading)
    corners = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1], [1, 1]]) * [0.5 * length, 0.5 * width]
    ax.plot(x + c * corners[:, 0] - s * corners[:, 1], y + s * corners[:, 0] + c * corners[:, 1],
            color=colour, lw=1.0)


def highway_top_view(result: EpisodeResult, track: Track, ego_axes: tuple[float, float],
                     view: float = 40.0):
    """Top view: the whole lap with ego and traffic paths, and a zoom on the closest approach.

    The zoom shows the cars' 5 m x 2 m bodies and their ellipses (the ego's semi-axes
    ``ego_axes`` [m]), the policy's plan at that moment (if recorded) and the obstacles'
    constant-speed extrapolation over GA-MPC's 2.4 s horizon.
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13, 6), dpi=110)
    axes = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.4, 1]})
    k = int(np.argmin(result.clearances.min(axis=1))) if result.clearances.size else 0
    ego = track.to_global(result.states[:, IX_S], result.states[:, IX_Y])
    for ax in axes:
        left, right = track.edges()
        centre = track.position(np.linspace(0.0, track.length, 2000))
        for line, style in ((left, "-"), (right, "-"), (centre, "--")):
            ax.plot(line[:, 0], line[:, 1], style, color="0.45", lw=0.8)
        ax.plot(ego[:, 0], ego[:, 1], color="#1f77b4", lw=0.5, alpha=0.6)
        for j in range(result.obstacles.shape[1]):
            o = track.to_global(result.obstacles[:, j, IO_S], result.obstacles[:, j, IO_Y])
            ax.plot(o[:, 0], o[:, 1], color="#d62728", lw=0.5, alpha=0.6)
        ax.set_aspect("equal")
        ax.set_xlabel("X [m]")
        ax.set_ylabel("Y [m]")
    zoom = axes[1]
    x = result.states[k]
    zoom.fill(*ellipse_outline(*ego[k], x[IX_PSI], *ego_axes).T, color="#1f77b4", alpha=0.3)
    _box(zoom, *ego[k], x[IX_PSI], HIGHWAY_LENGTH, HIGHWAY_WIDTH, "#1f77b4")
    for row in result.obstacles[k]:
        oxy = track.to_global(row[IO_S], row[IO_Y])
        heading = float(track.heading(row[IO_S])) + row[IO_THETA]
        zoom.fill(*ellipse_outline(*oxy, heading, row[IO_A], row[IO_B]).T, color="#d62728",
                  alpha=0.3)
        _box(zoom, *oxy, heading, HIGHWAY_LENGTH, HIGHWAY_WIDTH, "#d62728")
        t = np.linspace(0.0, 2.4, 13)
        path = track.to_global(row[IO_S] + row[IO_VS] * t, row[IO_Y] + row[IO_VY] * t)
        zoom.plot(path[:, 0], path[:, 1], color="#d62728", lw=1.5, label="obstacle, 2.4 s")
    plan = result.plans[min(k, len(result.plans) - 1)] if result.plans else None
    if plan is not None:
        pxy = track.to_global(plan[:, IX_S], plan[:, IX_Y])
        zoom.plot(pxy[:, 0], pxy[:, 1], color="#2ca02c", lw=2.0, label="plan, 2.4 s")
    zoom.set_xlim(ego[k, 0] - view / 2, ego[k, 0] + view / 2)
    zoom.set_ylim(ego[k, 1] - view / 2, ego[k, 1] + view / 2)
    zoom.legend(loc="upper right", fontsize=8)
    zoom.set_title(f"closest approach: t = {result.t[k]:.1f} s, gap "
                   f"{result.clearances[k].min():.2f} m" if result.clearances.size else "")
    m = result.metrics
    axes[0].set_title(f"{result.spec.policy} on highway-env {result.spec.scenario}, seed "
                      f"{result.spec.seed}: {m['termination']} after {m['duration_s']:.0f} s, "
                      f"{m['laps']:.2f} laps")
    return fig


def write_highway_summary(results: Sequence[EpisodeResult], out_dir: Path, title: str) -> Path:
    """summary.md: the per-policy table, then every episode (:func:`summary_markdown`)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "summary.md"
    path.write_text(summary_markdown(results, title))
    return path


def write_top_views(results: Sequence[EpisodeResult], config: BridgeConfig, out_dir: Path
                    ) -> list[Path]:
    """For each policy's first episode, a top-view PNG (:func:`highway_top_view`); the paths."""
    track = racetrack_track(config.env_id)
    written = []
    for policy in dict.fromkeys(r.spec.policy for r in results):
        first = next(r for r in results if r.spec.policy == policy)
        fig = highway_top_view(first, track, body_ellipse(HIGHWAY_LENGTH, HIGHWAY_WIDTH,
                                                          config.ellipse))
        name = portable(f"top_{first.spec.scenario}_{policy}_seed{first.spec.seed}")
        png = out_dir / f"{name}.png"
        fig.savefig(png, bbox_inches="tight")
        written.append(png)
    return written
