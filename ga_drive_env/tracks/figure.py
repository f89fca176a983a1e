"""Figures of tracks: a fit over its points (``ga-drive-track``), a gallery of roads.

matplotlib is imported when a figure is drawn, and only its object API is used (no pyplot
state), so this runs headless.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np

from ga_drive_env.tracks.track import Track


def fit_figure(track: Track, points: np.ndarray):
    """The centreline, road edges and knots over the points, and curvature and residual along s.

    Args:
        track: the fitted track.
        points: (N, 2) the points it was fitted to [m].

    Returns:
        A matplotlib ``Figure``.
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 8), dpi=110, layout="constrained")
    grid = fig.add_gridspec(2, 2, height_ratios=(3, 1))
    ax = fig.add_subplot(grid[0, :])
    ax.plot(points[:, 0], points[:, 1], ".", ms=2, color="0.55", label="points")
    centre = track.position(np.linspace(0.0, track.length, 4000))
    ax.plot(centre[:, 0], centre[:, 1], color="tab:blue", lw=1.2, label="fitted centreline")
    for k, edge in enumerate(track.edges()):
        ax.plot(edge[:, 0], edge[:, 1], color="black", lw=0.7, label=None if k else "road edges")
    ax.plot(track.points[:-1, 0], track.points[:-1, 1], "o", ms=2.5, color="tab:orange",
            label=f"{track.n_knots} knots")
    ax.plot(*track.points[0], "s", ms=7, color="tab:red", label="s = 0")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    radius, s_radius = track.smallest_radius()
    report = track.fit_report
    residual = ("" if report is None else
                f", residual rms {report.rms_residual:.3f} m (max {report.max_residual:.3f} m)")
    ax.set_title(f"{track.name}: {track.length:.1f} m{residual}, smallest radius {radius:.1f} m "
                 f"at s = {s_radius:.1f} m")
    s = np.linspace(0.0, track.length, 4000)
    ax_k = fig.add_subplot(grid[1, 0])
    ax_k.plot(s, track.curvature(s), lw=0.8)
    ax_k.set_xlabel("s [m]")
    ax_k.set_ylabel("curvature [1/m]")
    ax_k.grid(alpha=0.3)
    ax_r = fig.add_subplot(grid[1, 1])
    s_pts, y_pts = track.to_frenet(points[:, 0], points[:, 1])
    ax_r.plot(s_pts, y_pts, ".", ms=2, color="0.4")
    ax_r.set_xlabel("s [m]")
    ax_r.set_ylabel("point offset y [m]")
    ax_r.grid(alpha=0.3)
    return fig


def save_fit_figure(track: Track, points: np.ndarray, path: str | os.PathLike) -> None:
    """Write :func:`fit_figure` as an image (PNG by the file's extension)."""
    fit_figure(track, points).savefig(path)


def gallery_figure(tracks: Sequence[Track], titles: Sequence[str], ncols: int = 4):
    """The road edges of several tracks, one panel each with its title, s = 0 marked.

    Args:
        tracks: the tracks, drawn row by row.
        titles: one title per track.
        ncols: panels per row.

    Returns:
        A matplotlib ``Figure``.
    """
    from matplotlib.figure import Figure

    nrows = -(-len(tracks) // ncols)
    fig = Figure(figsize=(4.0 * ncols, 3.6 * nrows), dpi=100, layout="constrained")
    for k, (track, title) in enumerate(zip(tracks, titles, strict=True)):
        ax = fig.add_subplot(nrows, ncols, k + 1)
        centre = track.position(np.linspace(0.0, track.length, 4000))
        ax.plot(centre[:, 0], centre[:, 1], color="0.6", lw=0.5, ls="--")
        for edge in track.edges():
            ax.plot(edge[:, 0], edge[:, 1], color="black", lw=0.6)
        ax.plot(*track.points[0], ">", ms=6, color="tab:red")
        ax.set_aspect("equal")
        ax.set_title(title, fontsize=9)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    return fig
