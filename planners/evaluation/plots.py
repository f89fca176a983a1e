"""Figures of the paper's experiments from evaluation results (matplotlib, Agg-safe).

Each function takes results and returns a Figure; :func:`write_figures` picks the ones that
fit the scenarios present and saves PNGs.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ga_drive_env.kernels.obstacles import IO_A, IO_B, IO_S, IO_THETA, IO_VS, IO_VY, IO_Y
from ga_drive_env.render import ellipse_outline
from ga_drive_env.state import IX_DELTA, IX_PSI, IX_S, IX_TAU, IX_VX, IX_Y
from ga_drive_env.tracks.track import Track
from planners.evaluation.episode import EpisodeResult

TURN_COLOURS = ("#2ca02c", "#d62728", "#9467bd", "#ff7f0e")
"""Turn 1..4 colours, as the paper shades its turns."""
HORIZON = 2.4
"""GA-MPC horizon, for drawing obstacles' extrapolated motion [s]."""


def _figure(*args, **kwargs):
    from matplotlib.figure import Figure

    return Figure(*args, **kwargs)


def _label(r: EpisodeResult) -> str:
    return f"{r.spec.policy} v={r.spec.v_ref:g} mu={r.spec.mu:g}"


def _line_styles(results: Sequence[EpisodeResult], label_of=_label) -> list[tuple[str, str | None]]:
    """(colour, legend label or None) per episode: one colour per label, in the legend once.

    The seeds of one configuration share a label, so they share a colour and one legend entry.
    """
    colours: dict[str, str] = {}
    styles = []
    for r in results:
        label = label_of(r)
        first = label not in colours
        colours.setdefault(label, f"C{len(colours) % 10}")
        styles.append((colours[label], label if first else None))
    return styles


def _draw_road(ax, track: Track) -> None:
    left, right = track.edges()
    ax.plot(left[:, 0], left[:, 1], color="#1f77b4", lw=0.8)
    ax.plot(right[:, 0], right[:, 1], color="#1f77b4", lw=0.8)
    for turn in track.turns():
        x, y = track.position(turn.s_apex)
        ax.add_patch(_circle(x, y, 14.0, TURN_COLOURS[(turn.number - 1) % 4]))
        ax.annotate(f"T{turn.number}", (x, y), fontsize=8, ha="center", va="center")
    ax.set_aspect("equal")
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]")


def _circle(x, y, r, colour):
    from matplotlib.patches import Circle

    return Circle((x, y), r, color=colour, alpha=0.15, lw=0)


def _draw_obstacles(ax, track: Track, obstacles: np.ndarray, alpha=0.8, motion=False) -> None:
    for row in obstacles:
        ox, oy = track.to_global(row[IO_S], row[IO_Y])
        heading = float(track.heading(row[IO_S])) + row[IO_THETA]
        pts = ellipse_outline(ox, oy, heading, row[IO_A], row[IO_B])
        ax.fill(pts[:, 0], pts[:, 1], color="#d62728", alpha=alpha, lw=0)
        if motion:  # the planner's linear extrapolation over its horizon (paper fig:res_13)
            t = np.linspace(0.0, HORIZON, 13)
            path = track.to_global(row[IO_S] + row[IO_VS] * t, row[IO_Y] + row[IO_VY] * t)
            ax.plot(path[:, 0], path[:, 1], color="black", lw=1.0)


def _draw_ego(ax, track: Track, state: np.ndarray) -> None:
    ex, ey = track.to_global(state[IX_S], state[IX_Y])
    pts = ellipse_outline(ex, ey, state[IX_PSI], 2.0, 0.95)
    ax.fill(pts[:, 0], pts[:, 1], color="#1f77b4", alpha=0.9, lw=0)


def _draw_plans(ax, track: Track, plans: Sequence, every: int, colour="#2ca02c") -> None:
    for k in range(0, len(plans), every):
        if plans[k] is not None:
            xy = track.to_global(plans[k][:, IX_S], plans[k][:, IX_Y])
            ax.plot(xy[:, 0], xy[:, 1], color=colour, lw=0.7, alpha=0.7)


def top_view(result: EpisodeResult, track: Track, plan_every: int = 20,
             snapshots: int = 6):
    """Track, closed-loop trajectory, planned horizons and obstacle snapshots (fig:res_7)."""
    fig = _figure(figsize=(9, 6), dpi=110)
    ax = fig.add_subplot()
    _draw_road(ax, track)
    _draw_plans(ax, track, result.plans, plan_every)
    xy = track.to_global(result.states[:, IX_S], result.states[:, IX_Y])
    ax.plot(xy[:, 0], xy[:, 1], color="#d62728", lw=1.2, label="closed loop")
    if result.obstacles.shape[1]:
        idx = np.linspace(0, len(result.obstacles) - 1, snapshots).astype(int)
        for i, k in enumerate(idx):
            _draw_obstacles(ax, track, result.obstacles[k], alpha=0.2 + 0.6 * i / snapshots)
    ax.set_title(f"{_label(result)} {result.spec.scenario}: {result.termination}")
    ax.legend(loc="upper right", fontsize=8)
    return fig


def _shade_turns(ax, track: Track, lo: float = -np.inf, hi: float = np.inf) -> None:
    for turn in track.turns():
        if turn.s_end > turn.s_start and turn.s_end > lo and turn.s_start < hi:
            ax.axvspan(turn.s_start, turn.s_end, color=TURN_COLOURS[(turn.number - 1) % 4],
                       alpha=0.15, lw=0)


SIGNALS = ((IX_Y, "y [m]", 1.0), (IX_VX, "V_x [m/s]", 1.0), (IX_DELTA, "delta [deg]",
           180 / np.pi), (IX_TAU, "tau [N m]", 1.0))


def signals_vs_s(results: Sequence[EpisodeResult], track: Track,
                 s_range: tuple[float, float] | None = None, title: str = ""):
    """y, V_x, delta, tau against s with turns shaded, one line per episode (fig:res_8)."""
    fig = _figure(figsize=(9, 8), dpi=110)
    axes = fig.subplots(len(SIGNALS), 1, sharex=True)
    lo, hi = s_range or (-np.inf, np.inf)
    for ax, (ix, name, scale) in zip(axes, SIGNALS, strict=True):
        _shade_turns(ax, track, lo, hi)
        for r, (colour, label) in zip(results, _line_styles(results), strict=True):
            s = r.states[:, IX_S]
            keep = (s >= lo) & (s <= hi)
            ax.plot(s[keep], r.states[keep, ix] * scale, lw=1.0, color=colour, label=label)
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
    for bound in (track.bound_low, track.bound_high):
        axes[0].axhline(bound, color="black", ls="--", lw=0.8)
    axes[-1].set_xlabel("s [m]")
    axes[0].legend(fontsize=7, ncol=2)
    fig.suptitle(title)
    return fig


def friction_turns(results: Sequence[EpisodeResult], track: Track):
    """The friction sweep at turns 1 and 2 (fig:res_10t): y, V_x, delta, tau per mu."""
    turns = track.turns()[:2]
    ends: dict[float, set[str]] = {}
    for r in results:
        ends.setdefault(r.spec.mu, set()).add(r.termination)
    styles = _line_styles(
        results, lambda r: f"mu={r.spec.mu:g} ({', '.join(sorted(ends[r.spec.mu]))})")
    fig = _figure(figsize=(12, 8), dpi=110)
    axes = fig.subplots(len(SIGNALS), len(turns), sharex="col", squeeze=False)
    for col, turn in enumerate(turns):
        lo, hi = turn.s_start - 15.0, turn.s_end + 15.0
        for row, (ix, name, scale) in enumerate(SIGNALS):
            ax = axes[row, col]
            _shade_turns(ax, track, lo, hi)
            for r, (colour, label) in zip(results, styles, strict=True):
                s = r.states[:, IX_S]
                keep = (s >= lo) & (s <= hi)
                ax.plot(s[keep], r.states[keep, ix] * scale, lw=1.0, color=colour, label=label)
            ax.set_ylabel(name)
            ax.grid(alpha=0.3)
        axes[0, col].set_title(f"turn {turn.number} (R {turn.min_radius:.1f} m)")
        for bound in (track.bound_low, track.bound_high):
            axes[0, col].axhline(bound, color="black", ls="--", lw=0.8)
        axes[-1, col].set_xlabel("s [m]")
    axes[0, 0].legend(fontsize=7)
    return fig


def parked_comparison(results: Sequence[EpisodeResult], track: Track):
    """Y and V_x from the parked car to the end of turn 1 at each speed (fig:res_12)."""
    fig = _figure(figsize=(9, 6), dpi=110)
    ax_y, ax_v = fig.subplots(2, 1, sharex=True)
    turn1 = track.turns()[0]
    obstacle = results[0].obstacles[0, 0]
    lo, hi = obstacle[IO_S] - 40.0, turn1.s_end + 10.0
    s_box = np.linspace(obstacle[IO_S] - obstacle[IO_A], obstacle[IO_S] + obstacle[IO_A], 50)
    half = obstacle[IO_B] * np.sqrt(np.clip(1 - ((s_box - obstacle[IO_S]) / obstacle[IO_A])**2,
                                            0, 1))
    ax_y.fill_between(s_box, obstacle[IO_Y] - half, obstacle[IO_Y] + half, color="#d62728",
                      alpha=0.5, label="parked car")
    for ax in (ax_y, ax_v):
        _shade_turns(ax, track, lo, hi)
    for r, (colour, label) in zip(results, _line_styles(results), strict=True):
        s = r.states[:, IX_S]
        keep = (s >= lo) & (s <= hi)
        ax_y.plot(s[keep], r.states[keep, IX_Y], color=colour, label=label)
        ax_v.plot(s[keep], r.states[keep, IX_VX], color=colour)
    for bound in (track.bound_low, track.bound_high):
        ax_y.axhline(bound, color="black", ls="--", lw=0.8)
    ax_y.set_ylabel("y [m]")
    ax_v.set_ylabel("V_x [m/s]")
    ax_v.set_xlabel("s [m]")
    ax_y.legend(fontsize=7)
    return fig


def traffic_frames(result: EpisodeResult, track: Track, n_frames: int = 4,
                   view: float = 45.0):
    """Frames of the traffic run around the closest encounters (fig:res_13_a..e)."""
    k_all = np.arange(len(result.clearances))
    if result.clearances.shape[1]:
        # the moment of closest approach to each obstacle, then fill with evenly spaced times
        picks = sorted({int(np.argmin(result.clearances[:, j]))
                        for j in range(result.clearances.shape[1])})
    else:
        picks = []
    extra = np.linspace(0, k_all[-1], n_frames + 2)[1:-1].astype(int)
    picks = sorted(set(picks) | set(extra.tolist()))[:n_frames]
    fig = _figure(figsize=(12, 3.8 * ((len(picks) + 1) // 2)), dpi=110, layout="constrained")
    axes = fig.subplots((len(picks) + 1) // 2, 2, squeeze=False).ravel()
    for ax, k in zip(axes, picks, strict=False):
        _draw_road(ax, track)
        xy = track.to_global(result.states[: k + 1, IX_S], result.states[: k + 1, IX_Y])
        ax.plot(xy[:, 0], xy[:, 1], color="#d62728", lw=1.2)
        plan = result.plans[min(k, len(result.plans) - 1)]
        if plan is not None:
            pxy = track.to_global(plan[:, IX_S], plan[:, IX_Y])
            ax.plot(pxy[:, 0], pxy[:, 1], color="#2ca02c", lw=2.0)
        _draw_obstacles(ax, track, result.obstacles[k], motion=True)
        _draw_ego(ax, track, result.states[k])
        ax.set_xlim(xy[-1, 0] - view / 2, xy[-1, 0] + view / 2)
        ax.set_ylim(xy[-1, 1] - view / 3, xy[-1, 1] + view / 3)
        ax.set_title(f"t = {result.t[k]:.1f} s, v = {result.states[k, IX_VX]:.1f} m/s",
                     fontsize=9)
    for ax in axes[len(picks):]:
        ax.set_axis_off()
    return fig


def compute_time(results: Sequence[EpisodeResult], period: float = 0.05):
    """Maximum planning frequency 1 / compute time at each step vs the 20 Hz period (fig:res_14)."""
    fig = _figure(figsize=(9, 4), dpi=110)
    ax = fig.add_subplot()
    for r, (colour, label) in zip(results, _line_styles(results), strict=True):
        ax.semilogy(r.t[1:], 1.0 / np.maximum(r.plan_times, 1e-6), ".", ms=2, color=colour,
                    label=label)
    ax.axhline(1.0 / period, color="#d62728", lw=1.5, label="controller rate (20 Hz)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("max frequency [Hz]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, markerscale=4)
    return fig


def write_figures(results: Sequence[EpisodeResult], track: Track, out_dir: Path,
                  top_views: bool = True) -> list[Path]:
    """Save the figures that fit the scenarios present; returns the PNG paths.

    ``top_views=False`` skips the one-per-episode top views (the comparison figures stay).
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []

    def save(fig, name):
        path = out_dir / name
        fig.savefig(path, bbox_inches="tight")
        written.append(path)

    for r in results if top_views else ():
        s = r.spec
        save(top_view(r, track), f"top_{s.scenario}_{s.policy}_v{s.v_ref:g}_mu{s.mu:g}"
                                 f"_seed{s.seed}.png".replace(":", "-").replace("/", "-"))
    by_scenario: dict[str, list[EpisodeResult]] = {}
    for r in results:
        by_scenario.setdefault(r.spec.scenario, []).append(r)
    for scenario, group in by_scenario.items():
        save(signals_vs_s(group, track, title=scenario), f"signals_{scenario}.png")
        if scenario == "friction":
            save(friction_turns(group, track), "friction_turns.png")
        if scenario == "parked":
            save(parked_comparison(group, track), "parked_speeds.png")
        if scenario == "traffic":
            for r in group:
                save(traffic_frames(r, track),
                     f"traffic_frames_{r.spec.policy}_seed{r.spec.seed}.png".replace(":", "-")
                     .replace("/", "-"))
    save(compute_time(results), "compute_time.png")
    return written
