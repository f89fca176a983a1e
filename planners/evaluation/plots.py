"""Figures of the paper's experiments from evaluation results (matplotlib, Agg-safe).

Each function takes results and returns a Figure; :func:`write_figures` picks the ones that
fit the scenarios present and saves PNGs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ga_drive_env.kernels.obstacles import IO_A, IO_B, IO_S, IO_THETA, IO_VS, IO_VY, IO_Y
from ga_drive_env.render import ellipse_outline
from ga_drive_env.scenarios import SCENARIO_NAMES, get_scenario
from ga_drive_env.state import IX_DELTA, IX_PSI, IX_S, IX_TAU, IX_VX, IX_Y
from ga_drive_env.tracks.track import Track, load_track
from planners.evaluation.episode import EpisodeResult
from planners.evaluation.metrics import WARM_UP_PLANS
from planners.evaluation.report import portable
from planners.evaluation.suite_report import outcome

TURN_COLOURS = ("#2ca02c", "#d62728", "#9467bd", "#ff7f0e")
"""Turn 1..4 colours, as the paper shades its turns."""
OBSTACLE_COLOURS = ("#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf")
"""Obstacle 1..5 colours (then repeating): none is the ego's, the path's or the plan's."""
EGO_COLOUR = "#1f77b4"
PATH_COLOUR = "#d62728"
PLAN_COLOUR = "#2ca02c"
ROAD_COLOUR = "#1f77b4"
HORIZON = 2.4
"""GA-MPC horizon, for drawing obstacles' extrapolated motion [s]."""


def _figure(*args, **kwargs):
    from matplotlib.figure import Figure

    return Figure(*args, **kwargs)


def _label(r: EpisodeResult) -> str:
    """Policy, reference speed and friction; a sampled scenario's drawn v_ref (its row's)."""
    v_ref = f"{r.spec.v_ref:g}" if math.isfinite(r.spec.v_ref) else f"{r.metrics['v_ref']:.3g}"
    return f"{r.spec.policy} v={v_ref} mu={r.spec.mu:g}"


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


def _patch(colour: str, label: str, alpha: float = 1.0):
    """A legend entry for a filled area."""
    from matplotlib.patches import Patch

    return Patch(facecolor=colour, alpha=alpha, lw=0, label=label)


def _line(colour: str, label: str, **style):
    """A legend entry for a line or a marker."""
    from matplotlib.lines import Line2D

    return Line2D([], [], color=colour, label=label, **style)


def _turns_in(track: Track, lo: float = -np.inf, hi: float = np.inf) -> list:
    """The turns that do not wrap past s = 0 and overlap [lo, hi] [m]."""
    return [t for t in track.turns() if t.s_end > t.s_start and t.s_end > lo and t.s_start < hi]


def _turn_colour(turn) -> str:
    return TURN_COLOURS[(turn.number - 1) % len(TURN_COLOURS)]


def _turn_handles(track: Track, lo: float = -np.inf, hi: float = np.inf) -> list:
    """Legend entries of the turns shaded between ``lo`` and ``hi`` [m]."""
    return [_patch(_turn_colour(t), f"turn {t.number} (R {t.min_radius:.1f} m)", alpha=0.3)
            for t in _turns_in(track, lo, hi)]


def _bound_handle(track: Track):
    if not getattr(track, "constant_width", True):  # the bounds follow the road's edges along s
        return _line("black", "planner bounds b_yl(s) / b_yh(s)", ls="--", lw=0.8)
    return _line("black", f"planner bounds y = {track.bound_low:g} / {track.bound_high:g} m",
                 ls="--", lw=0.8)


def _draw_bounds(ax, track: Track) -> None:
    """The planners' lateral bounds on a y-against-s panel: lines, or curves along s."""
    if getattr(track, "constant_width", True):
        for bound in (track.bound_low, track.bound_high):
            ax.axhline(bound, color="black", ls="--", lw=0.8)
        return
    lo, hi = ax.get_xlim()
    s = np.linspace(lo, hi, 2000)
    for bound in track.bounds(s):
        ax.plot(s, bound, color="black", ls="--", lw=0.8)
    ax.set_xlim(lo, hi)


def _obstacle_labels(result: EpisodeResult) -> list[str]:
    """One legend label per obstacle column: its name and speed at t = 0."""
    n = result.obstacles.shape[1]
    names = list(result.obstacle_names) if len(result.obstacle_names) == n else [""] * n
    labels = []
    for j, name in enumerate(names):
        v_s, v_y = result.obstacles[0, j, IO_VS], result.obstacles[0, j, IO_VY]
        motion = ("static" if v_s == 0.0 and v_y == 0.0 else
                  f"{np.hypot(v_s, v_y):.3g} m/s{', oncoming' if v_s < 0.0 else ''}")
        labels.append(f"obstacle {name or j + 1} ({motion})")
    return labels


def _obstacle_colour(j: int) -> str:
    return OBSTACLE_COLOURS[j % len(OBSTACLE_COLOURS)]


def _draw_road(ax, track: Track) -> None:
    """Road edges, and each turn as a shaded disc at its apex marked T1, T2, ..."""
    left, right = track.edges()
    ax.plot(left[:, 0], left[:, 1], color=ROAD_COLOUR, lw=0.8)
    ax.plot(right[:, 0], right[:, 1], color=ROAD_COLOUR, lw=0.8)
    for turn in track.turns():
        x, y = track.position(turn.s_apex)
        ax.add_patch(_circle(x, y, 14.0, _turn_colour(turn)))
        ax.annotate(f"T{turn.number}", (x, y), fontsize=8, ha="center", va="center")
    ax.set_aspect("equal")
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]")


def _road_handles(track: Track) -> list:
    """Legend entries of :func:`_draw_road`."""
    return [_line(ROAD_COLOUR, "road edges", lw=0.8)] + [
        _patch(_turn_colour(t), f"T{t.number}: turn {t.number} apex (R {t.min_radius:.1f} m)",
               alpha=0.3) for t in track.turns()]


def _circle(x, y, r, colour):
    from matplotlib.patches import Circle

    return Circle((x, y), r, color=colour, alpha=0.15, lw=0)


def _draw_obstacles(ax, track: Track, obstacles: np.ndarray, alpha=0.8, motion=False) -> None:
    """Obstacle ``j`` in ``OBSTACLE_COLOURS[j]``; ``motion`` adds its path over the horizon."""
    for j, row in enumerate(obstacles):
        ox, oy = track.to_global(row[IO_S], row[IO_Y])
        heading = float(track.heading(row[IO_S])) + row[IO_THETA]
        pts = ellipse_outline(ox, oy, heading, row[IO_A], row[IO_B])
        ax.fill(pts[:, 0], pts[:, 1], color=_obstacle_colour(j), alpha=alpha, lw=0)
        if motion:  # the planner's linear extrapolation over its horizon (paper fig:res_13)
            t = np.linspace(0.0, HORIZON, 13)
            path = track.to_global(row[IO_S] + row[IO_VS] * t, row[IO_Y] + row[IO_VY] * t)
            ax.plot(path[:, 0], path[:, 1], color="black", lw=1.0)


def _draw_ego(ax, track: Track, state: np.ndarray) -> None:
    ex, ey = track.to_global(state[IX_S], state[IX_Y])
    pts = ellipse_outline(ex, ey, state[IX_PSI], 2.0, 0.95)
    ax.fill(pts[:, 0], pts[:, 1], color=EGO_COLOUR, alpha=0.9, lw=0)


def _draw_plans(ax, track: Track, plans: Sequence, every: int, colour=PLAN_COLOUR) -> bool:
    """Every ``every``-th planned horizon; True if any was drawn."""
    drawn = False
    for k in range(0, len(plans), every):
        if plans[k] is not None:
            xy = track.to_global(plans[k][:, IX_S], plans[k][:, IX_Y])
            ax.plot(xy[:, 0], xy[:, 1], color=colour, lw=0.7, alpha=0.7)
            drawn = True
    return drawn


FRICTION_COLOUR = "#17becf"
"""Colour of the friction patches on the top view."""


def friction_patches(spec) -> tuple:
    """The friction patches an episode's plant drove on: its own, else its scenario's."""
    return spec.plant_friction().patches if spec.scenario in SCENARIO_NAMES else ()


def _draw_friction(ax, track: Track, patches: Sequence) -> list:
    """Each friction patch as a band across the road; its legend entries."""
    handles = []
    for patch in patches:
        s = np.linspace(patch.s_start, patch.s_end, 60)
        half = 0.5 * track.road_width
        band = np.vstack([track.to_global(s, np.full_like(s, half)),
                          track.to_global(s[::-1], np.full_like(s, -half))])
        ax.fill(band[:, 0], band[:, 1], color=FRICTION_COLOUR, alpha=0.35, lw=0)
        handles.append(_patch(FRICTION_COLOUR, f"mu {patch.mu:g} on s {patch.s_start:g}-"
                              f"{patch.s_end:g} m", alpha=0.35))
    return handles


def top_view(result: EpisodeResult, track: Track, plan_every: int = 20,
             snapshots: int = 6):
    """Track, closed-loop trajectory, planned horizons and obstacle snapshots (fig:res_7)."""
    fig = _figure(figsize=(9, 6), dpi=110)
    ax = fig.add_subplot()
    _draw_road(ax, track)
    handles = _road_handles(track) + _draw_friction(ax, track, friction_patches(result.spec))
    dt = float(result.t[1] - result.t[0]) if len(result.t) > 1 else 0.0
    if _draw_plans(ax, track, result.plans, plan_every):
        handles.append(_line(PLAN_COLOUR, f"planned horizon, every {plan_every}th step "
                                          f"({plan_every * dt:g} s)", lw=0.7))
    xy = track.to_global(result.states[:, IX_S], result.states[:, IX_Y])
    ax.plot(xy[:, 0], xy[:, 1], color=PATH_COLOUR, lw=1.2)
    ax.plot(*xy[0], "o", color="black", ms=5)
    ax.plot(*xy[-1], "X", color="black", ms=7)
    handles += [_line(PATH_COLOUR, "closed loop (driven path)", lw=1.2),
                _line("black", "start", ls="", marker="o", ms=5),
                _line("black", f"end: {result.termination}", ls="", marker="X", ms=7)]
    if result.obstacles.shape[1]:
        idx = np.linspace(0, len(result.obstacles) - 1, snapshots).astype(int)
        for i, k in enumerate(idx):
            _draw_obstacles(ax, track, result.obstacles[k], alpha=0.2 + 0.6 * i / snapshots)
        for j, label in enumerate(_obstacle_labels(result)):
            handles.append(_patch(_obstacle_colour(j), label, alpha=0.7))
            ox, oy = track.to_global(result.obstacles[idx[-1], j, IO_S],
                                     result.obstacles[idx[-1], j, IO_Y])
            ax.annotate(label.split(" (")[0].removeprefix("obstacle "), (ox, oy),
                        xytext=(4, 4), textcoords="offset points", fontsize=7)
        times = ", ".join(f"{result.t[k]:.1f}" for k in idx)
        ax.text(0.0, -0.12, f"Obstacles drawn at t = {times} s (fainter = earlier); "
                            "name at the last snapshot.", transform=ax.transAxes, fontsize=8,
                va="top")
    ax.set_title(f"{_label(result)} {result.spec.scenario}: {result.termination}")
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    return fig


def _shade_turns(ax, track: Track, lo: float = -np.inf, hi: float = np.inf) -> None:
    for turn in _turns_in(track, lo, hi):
        ax.axvspan(turn.s_start, turn.s_end, color=_turn_colour(turn), alpha=0.15, lw=0)


SIGNALS = ((IX_Y, "y [m]", 1.0), (IX_VX, "V_x [m/s]", 1.0), (IX_DELTA, "delta [deg]",
           180 / np.pi), (IX_TAU, "tau [N m]", 1.0))


def _signal_legend(fig, handles: list, ncol: int = 3) -> None:
    """One legend below the panels for the episodes, the turn bands and the bounds."""
    fig.legend(handles=handles, loc="outside lower center", ncol=ncol, fontsize=8)


def signals_vs_s(results: Sequence[EpisodeResult], track: Track,
                 s_range: tuple[float, float] | None = None, title: str = ""):
    """y, V_x, delta, tau against s with turns shaded, one line per episode (fig:res_8).

    Episodes whose policy estimated the friction (``diagnostics["mu_hat"]``,
    :mod:`planners.adaptive`) add a panel of the estimate against the plant's mu.
    """
    estimates = any("mu_hat" in getattr(r, "diagnostics", {}) for r in results)
    fig = _figure(figsize=(9, 10.5 if estimates else 8.5), dpi=110, layout="constrained")
    axes = fig.subplots(len(SIGNALS) + estimates, 1, sharex=True)
    lo, hi = s_range or (-np.inf, np.inf)
    handles = []
    for ax, (ix, name, scale) in zip(axes, SIGNALS, strict=False):
        _shade_turns(ax, track, lo, hi)
        for r, (colour, label) in zip(results, _line_styles(results), strict=True):
            s = r.states[:, IX_S]
            keep = (s >= lo) & (s <= hi)
            ax.plot(s[keep], r.states[keep, ix] * scale, lw=1.0, color=colour)
            if label is not None and ax is axes[0]:
                handles.append(_line(colour, label, lw=1.0))
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
    _draw_bounds(axes[0], track)
    if estimates:
        handles += _draw_friction_estimate(axes[-1], results, track, lo, hi)
    axes[-1].set_xlabel("s [m] (distance along the centreline)")
    _signal_legend(fig, handles + _turn_handles(track, lo, hi) + [_bound_handle(track)])
    fig.suptitle(f"{title}: signals along the lap (shaded bands: turns)" if title else
                 "signals along the lap (shaded bands: turns)")
    return fig


def _draw_friction_estimate(ax, results: Sequence[EpisodeResult], track: Track, lo: float,
                            hi: float) -> list:
    """Each episode's friction estimate with a +-2 std band, and its plant mu dashed.

    Returns:
        The legend entries of the panel.
    """
    _shade_turns(ax, track, lo, hi)
    top = 0.9
    for r, (colour, _) in zip(results, _line_styles(results), strict=True):
        diagnostics = getattr(r, "diagnostics", {})
        if "mu_hat" not in diagnostics:
            continue
        mu_hat = diagnostics["mu_hat"]
        s = r.states[: len(mu_hat), IX_S]  # the estimate behind the action at each state
        keep = (s >= lo) & (s <= hi)
        ax.plot(s[keep], mu_hat[keep], lw=1.0, color=colour)
        if "mu_std" in diagnostics:
            band = 2.0 * diagnostics["mu_std"][keep]
            ax.fill_between(s[keep], mu_hat[keep] - band, mu_hat[keep] + band, color=colour,
                            alpha=0.08, lw=0)
        if keep.any():
            plant = r.spec.plant_friction().at(s[keep])
            ax.plot(s[keep], plant, color=colour, ls="--", lw=0.8)
            top = max(top, float(np.max(mu_hat[keep])), float(np.max(plant)))
    ax.set_ylim(0.0, top + 0.1)  # the bands start at +-2 std0 about the nominal mu
    ax.set_ylabel("mu [-]")
    ax.grid(alpha=0.3)
    return [_line("grey", "friction estimate (band: +-2 std)", lw=1.0),
            _line("grey", "plant mu", ls="--", lw=0.8)]


def friction_turns(results: Sequence[EpisodeResult], track: Track):
    """The friction sweep at turns 1 and 2 (fig:res_10t): y, V_x, delta, tau per mu."""
    turns = track.turns()[:2]
    ends: dict[float, set[str]] = {}
    for r in results:
        ends.setdefault(r.spec.mu, set()).add(r.termination)
    styles = _line_styles(
        results, lambda r: f"mu={r.spec.mu:g} ({', '.join(sorted(ends[r.spec.mu]))})")
    fig = _figure(figsize=(12, 8.5), dpi=110, layout="constrained")
    axes = fig.subplots(len(SIGNALS), len(turns), sharex="col", squeeze=False)
    handles = [_line(colour, label, lw=1.0) for colour, label in styles if label is not None]
    for col, turn in enumerate(turns):
        lo, hi = turn.s_start - 15.0, turn.s_end + 15.0
        for row, (ix, name, scale) in enumerate(SIGNALS):
            ax = axes[row, col]
            _shade_turns(ax, track, lo, hi)
            for r, (colour, _) in zip(results, styles, strict=True):
                s = r.states[:, IX_S]
                keep = (s >= lo) & (s <= hi)
                ax.plot(s[keep], r.states[keep, ix] * scale, lw=1.0, color=colour)
            ax.set_ylabel(name)
            ax.grid(alpha=0.3)
        axes[0, col].set_title(f"turn {turn.number} (R {turn.min_radius:.1f} m)")
        _draw_bounds(axes[0, col], track)
        axes[-1, col].set_xlabel("s [m]")
    _signal_legend(fig, handles + _turn_handles(track, *_span(turns)) + [_bound_handle(track)],
                   ncol=4)
    fig.suptitle("friction sweep: plant mu per line (planner keeps mu = 0.7); "
                 "in brackets how the runs ended")
    return fig


def _span(turns) -> tuple[float, float]:
    """The s range [m] the turn panels show."""
    if not turns:
        return (0.0, 0.0)
    return turns[0].s_start - 15.0, max(t.s_end for t in turns) + 15.0


def parked_comparison(results: Sequence[EpisodeResult], track: Track):
    """Y and V_x from the parked car to the end of turn 1 at each speed (fig:res_12)."""
    fig = _figure(figsize=(9, 6.5), dpi=110, layout="constrained")
    ax_y, ax_v = fig.subplots(2, 1, sharex=True)
    turn1 = track.turns()[0]
    obstacle = results[0].obstacles[0, 0]
    lo, hi = obstacle[IO_S] - 40.0, turn1.s_end + 10.0
    s_box = np.linspace(obstacle[IO_S] - obstacle[IO_A], obstacle[IO_S] + obstacle[IO_A], 50)
    half = obstacle[IO_B] * np.sqrt(np.clip(1 - ((s_box - obstacle[IO_S]) / obstacle[IO_A])**2,
                                            0, 1))
    ax_y.fill_between(s_box, obstacle[IO_Y] - half, obstacle[IO_Y] + half,
                      color=_obstacle_colour(0), alpha=0.6)
    for ax in (ax_y, ax_v):
        _shade_turns(ax, track, lo, hi)
    handles = []
    for r, (colour, label) in zip(results, _line_styles(results), strict=True):
        s = r.states[:, IX_S]
        keep = (s >= lo) & (s <= hi)
        ax_y.plot(s[keep], r.states[keep, IX_Y], color=colour)
        ax_v.plot(s[keep], r.states[keep, IX_VX], color=colour)
        if label is not None:
            handles.append(_line(colour, label))
    _draw_bounds(ax_y, track)
    ax_y.set_ylabel("y [m]")
    ax_v.set_ylabel("V_x [m/s]")
    ax_v.set_xlabel("s [m]")
    obstacle_label = _obstacle_labels(results[0])[0] if results[0].obstacles.shape[1] else ""
    handles += [_patch(_obstacle_colour(0), f"{obstacle_label}: its outline in (s, y)",
                       alpha=0.6), *_turn_handles(track, lo, hi), _bound_handle(track)]
    _signal_legend(fig, handles)
    fig.suptitle("passing the parked car, then turn 1, at each reference speed")
    return fig


def traffic_frames(result: EpisodeResult, track: Track, n_frames: int = 4,
                   view: float = 45.0):
    """Frames of the traffic run around the closest encounters (fig:res_13_a..e)."""
    k_all = np.arange(len(result.clearances))
    n_obstacles = result.clearances.shape[1]
    # the moment of closest approach to each obstacle first, then evenly spaced times
    closest: dict[int, int] = {}  # step -> the obstacle closest then, if at its closest
    for j in range(n_obstacles):
        k = int(np.argmin(result.clearances[:, j]))
        if k not in closest or result.clearances[k, j] < result.clearances[k, closest[k]]:
            closest[k] = j
    picks = list(closest)[:n_frames]
    for k in np.linspace(0, k_all[-1], n_frames + 2)[1:-1].astype(int).tolist():
        if len(picks) < n_frames and k not in picks:
            picks.append(k)
    picks.sort()
    labels = _obstacle_labels(result)
    names = [label.split(" (")[0] for label in labels]
    fig = _figure(figsize=(12, 3.8 * ((len(picks) + 1) // 2) + 0.8), dpi=110,
                  layout="constrained")
    axes = fig.subplots((len(picks) + 1) // 2, 2, squeeze=False).ravel()
    any_plan = False
    for ax, k in zip(axes, picks, strict=False):
        _draw_road(ax, track)
        xy = track.to_global(result.states[: k + 1, IX_S], result.states[: k + 1, IX_Y])
        ax.plot(xy[:, 0], xy[:, 1], color=PATH_COLOUR, lw=1.2)
        plan = result.plans[min(k, len(result.plans) - 1)]
        if plan is not None:
            pxy = track.to_global(plan[:, IX_S], plan[:, IX_Y])
            ax.plot(pxy[:, 0], pxy[:, 1], color=PLAN_COLOUR, lw=2.0)
            any_plan = True
        _draw_obstacles(ax, track, result.obstacles[k], motion=True)
        _draw_ego(ax, track, result.states[k])
        ax.set_xlim(xy[-1, 0] - view / 2, xy[-1, 0] + view / 2)
        ax.set_ylim(xy[-1, 1] - view / 3, xy[-1, 1] + view / 3)
        title = f"t = {result.t[k]:.1f} s, v = {result.states[k, IX_VX]:.1f} m/s"
        if n_obstacles:
            j = closest.get(k, int(np.argmin(result.clearances[k])))
            when = "closest approach to" if k in closest else "nearest:"
            title += f"; {when} {names[j]}, gap {result.clearances[k, j]:.2f} m"
        ax.set_title(title, fontsize=9)
    for ax in axes[len(picks):]:
        ax.set_axis_off()
    handles = [_patch(EGO_COLOUR, "ego (now)", alpha=0.9),
               _line(PATH_COLOUR, "ego's driven path", lw=1.2)]
    if any_plan:
        handles.append(_line(PLAN_COLOUR, f"ego's planned horizon ({HORIZON:g} s)", lw=2.0))
    handles += [_patch(_obstacle_colour(j), label, alpha=0.8) for j, label in enumerate(labels)]
    if n_obstacles:
        handles.append(_line("black", f"obstacle motion over {HORIZON:g} s, as predicted "
                                      "(constant velocity)", lw=1.0))
    handles += _road_handles(track)
    fig.legend(handles=handles, loc="outside lower center", ncol=3, fontsize=8)
    fig.suptitle(f"{_label(result)} {result.spec.scenario}: frames at each obstacle's closest "
                 f"approach ({result.termination})")
    return fig


def compute_time(results: Sequence[EpisodeResult], period: float = 0.05):
    """Compute time of every ``act`` call against the control period (fig:res_14).

    The paper plots the maximum planning frequency 1 / compute time; the right axis gives it.
    The first :data:`~planners.evaluation.metrics.WARM_UP_PLANS` calls of each episode are
    drawn apart and left out of the statistics, as in metrics.csv.
    """
    fig = _figure(figsize=(9, 5), dpi=110, layout="constrained")
    ax = fig.add_subplot()
    keys = [_label(r) for r in results]
    for r, key, (colour, label) in zip(results, keys, _line_styles(results), strict=True):
        ms = 1e3 * np.maximum(r.plan_times, 1e-9)
        ax.semilogy(r.t[1:][WARM_UP_PLANS:], ms[WARM_UP_PLANS:], ".", ms=2, color=colour)
        ax.semilogy(r.t[1:][:WARM_UP_PLANS], ms[:WARM_UP_PLANS], "x", ms=5, color=colour)
        if label is None:
            continue
        steps = 1e3 * np.concatenate([q.plan_times[WARM_UP_PLANS:]
                                      for q, k in zip(results, keys, strict=True) if k == key])
        n_episodes = sum(k == key for k in keys)
        if steps.size:
            p50, p95 = np.percentile(steps, [50, 95])
            ax.axhline(p95, color=colour, ls="--", lw=0.9)
            label += (f": median {p50:.3g} ms, p95 {p95:.3g} ms, max {steps.max():.3g} ms"
                      f" ({steps.size} calls, {n_episodes} episode"
                      f"{'s' if n_episodes > 1 else ''})")
        ax.plot([], [], ".", ms=2, color=colour, label=label)
    ax.axhline(1e3 * period, color="black", lw=1.8,
               label=f"real-time limit: control period {1e3 * period:g} ms "
                     f"({1.0 / period:g} Hz)")
    ax.set_xlabel("t [s] (episode time)")
    ax.set_ylabel("compute time per act() call [ms]")
    right = ax.secondary_yaxis("right", functions=(_ms_to_hz, _ms_to_hz))
    right.set_ylabel("max planning frequency = 1 / compute time [Hz]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, markerscale=4, loc="upper left", bbox_to_anchor=(0.0, -0.14))
    ax.set_title("compute time of each control step (wall clock, this machine)")
    fig.text(0.01, 0.0, "Dots: one act() call each; crosses: each episode's first call "
                        "(compilation, warm-up), left out of the statistics. Dashed: the 95th "
                        "percentile (p95) of a configuration's calls, all its episodes "
                        "together: 95 % of its steps were computed faster.\nAbove the black "
                        "line a step took longer than the control period, so the policy would "
                        "not keep up in real time.", fontsize=8, va="top")
    return fig


def _ms_to_hz(x):
    """Convert a compute time [ms] to a frequency [Hz] and back: 1000 / x, NaN at 0."""
    x = np.asarray(x, dtype=float)
    with np.errstate(divide="ignore"):
        return 1e3 / np.where(x > 0.0, x, np.nan)


SCENARIO_FIGURES = {
    "friction_turns": lambda group, track: [(friction_turns(group, track),
                                             "friction_turns.png")],
    "parked_speeds": lambda group, track: [(parked_comparison(group, track),
                                            "parked_speeds.png")],
    "traffic_frames": lambda group, track: [
        (traffic_frames(r, track), portable(f"traffic_frames_{r.spec.policy}_seed{r.spec.seed}"
                                            ".png")) for r in group],
}
"""A scenario's own figures, named in its ``figures`` (ga_drive_env/data/scenarios.json):
name -> (episodes of the scenario, track) -> [(figure, file name)]."""


def write_figures(results: Sequence[EpisodeResult], track: Track, out_dir: Path,
                  top_views: bool = True, compute_times: bool = True) -> list[Path]:
    """Save the figures that fit the scenarios present; returns the PNG paths.

    File names are portable (:func:`~planners.evaluation.report.portable`: a policy's options
    ``ga-mpc:n_pop=100`` are ``ga-mpc-n_pop-100`` in them).

    ``top_views=False`` skips the one-per-episode top views (the comparison figures stay);
    ``compute_times=False`` skips the compute-time figure, which spans every episode given
    (for a run that re-ran only some of a policy's episodes).
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []

    def save(fig, name):
        path = out_dir / name
        fig.savefig(path, bbox_inches="tight")
        written.append(path)

    for r in results if top_views else ():
        s = r.spec
        save(top_view(r, track), portable(f"top_{s.scenario}_{s.policy}_v{s.v_ref:g}"
                                          f"_mu{s.mu:g}_seed{s.seed}.png"))
    by_scenario: dict[str, list[EpisodeResult]] = {}
    for r in results:
        by_scenario.setdefault(r.spec.scenario, []).append(r)
    for scenario, group in by_scenario.items():
        save(signals_vs_s(group, track, title=scenario), f"signals_{scenario}.png")
        for figure in get_scenario(scenario).figures:
            if figure not in SCENARIO_FIGURES:
                raise ValueError(f"scenario {scenario!r}: unknown figure {figure!r}; allowed: "
                                 f"{', '.join(SCENARIO_FIGURES)}")
            for fig, name in SCENARIO_FIGURES[figure](group, track):
                save(fig, name)
    if compute_times:
        save(compute_time(results), "compute_time.png")
    return written


def write_failure_views(results: Sequence[EpisodeResult], out_dir: Path,
                        limit: int = 12) -> list[Path]:
    """Top views of the first ``limit`` failed episodes of a suite run, each on its own road.

    File names say suite, episode and policy (``failure_urban-test_17_ga-mpc.png``).
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for r in [r for r in results if outcome(r.metrics) != "success"][:limit]:
        s = r.spec
        fig = top_view(r, load_track(s.track))
        path = out_dir / portable(f"failure_{s.suite}_{s.episode}_{s.policy}.png")
        fig.savefig(path, bbox_inches="tight")
        written.append(path)
    return written
