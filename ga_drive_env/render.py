"""Top-view drawing of the env (matplotlib, imported lazily; works headless with Agg)."""

from __future__ import annotations

import os
import sys
import warnings
from collections.abc import Mapping

import numpy as np

from ga_drive_env.kernels.obstacles import IO_A, IO_B, IO_S, IO_THETA, IO_Y
from ga_drive_env.state import IX_PSI, IX_S, IX_VX, IX_Y
from ga_drive_env.tracks.track import Track
from ga_drive_env.vehicle import VehicleParams

VIEW_SIZE = 60.0
"""Side of the square view that follows the ego [m]."""
FRAME_PIXELS = 480
"""Frame side [px]."""


WINDOW_TOOLKITS = ("gtk", "qt", "tk", "wx")
"""Prefixes of matplotlib's backends that open a window through a display server (X11 or
Wayland on Linux)."""


def _non_interactive_backends() -> list[str]:
    try:
        from matplotlib.backends import BackendFilter, backend_registry
    except ImportError:  # matplotlib < 3.9
        from matplotlib.rcsetup import non_interactive_bk

        return [b.lower() for b in non_interactive_bk]
    return backend_registry.list_builtin(BackendFilter.NON_INTERACTIVE)


def human_window_problem(backend: str, environ: Mapping[str, str] = os.environ,
                         platform: str = sys.platform) -> str | None:
    """Why ``render_mode="human"`` shows no window with matplotlib ``backend``, or None.

    A non-interactive backend (Agg, which matplotlib falls back to without a display, or one
    set by ``MPLBACKEND``) draws frames into memory only; on Linux a window toolkit needs
    ``DISPLAY`` or ``WAYLAND_DISPLAY``. Notebook and other backends are taken at their word.
    """
    name = backend.lower()
    no_display = platform.startswith("linux") and not (environ.get("DISPLAY")
                                                       or environ.get("WAYLAND_DISPLAY"))
    missing = "no DISPLAY or WAYLAND_DISPLAY is set"
    if name in _non_interactive_backends():
        return (f"matplotlib's backend is {backend!r}, which opens no window"
                + (f" ({missing})" if no_display else ""))
    if no_display and name.startswith(WINDOW_TOOLKITS):
        return f"{missing} for matplotlib's {backend!r} window"
    return None


def ellipse_outline(cx: float, cy: float, heading: float, a: float, b: float,
                    n: int = 40) -> np.ndarray:
    """(n, 2) points on an ellipse with semi-axis ``a`` along ``heading`` [rad]."""
    t = np.linspace(0.0, 2.0 * np.pi, n)
    c, s = np.cos(heading), np.sin(heading)
    px, py = a * np.cos(t), b * np.sin(t)
    return np.column_stack([cx + c * px - s * py, cy + s * px + c * py])


class Renderer:
    """Keeps one figure; each ``draw`` moves the artists and returns an RGB frame."""

    def __init__(self, track: Track, human: bool = False) -> None:
        import matplotlib

        if not human:
            from matplotlib.figure import Figure

            self._fig = Figure(figsize=(FRAME_PIXELS / 100, FRAME_PIXELS / 100), dpi=100)
        else:
            import matplotlib.pyplot as plt

            problem = human_window_problem(matplotlib.get_backend())
            if problem is not None:
                warnings.warn(f"render_mode='human' shows no window: {problem}. Use "
                              "render_mode='rgb_array' and record the frames, e.g. with "
                              "gymnasium.wrappers.RecordVideo (the 'video' extra)",
                              UserWarning, stacklevel=3)
            else:
                plt.ion()
            self._fig = plt.figure(figsize=(FRAME_PIXELS / 100, FRAME_PIXELS / 100), dpi=100)
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        self._canvas = FigureCanvasAgg(self._fig) if not human else self._fig.canvas
        self._human = human
        self._track = track
        ax = self._fig.add_axes((0, 0, 1, 1))
        ax.set_aspect("equal")
        ax.set_axis_off()
        ax.set_facecolor("#d9d9d9")
        left, right = track.edges()
        road = np.vstack([left, right[::-1]])
        ax.fill(road[:, 0], road[:, 1], color="#6e6e6e", zorder=0)
        ax.plot(left[:, 0], left[:, 1], color="white", lw=1.5, zorder=1)
        ax.plot(right[:, 0], right[:, 1], color="white", lw=1.5, zorder=1)
        centre = track.position(np.linspace(0, track.length, 2000))
        ax.plot(centre[:, 0], centre[:, 1], color="#f2d43d", lw=0.8, ls=(0, (4, 6)), zorder=1)
        self._ax = ax
        (self._trail,) = ax.plot([], [], color="#d62728", lw=1.5, zorder=3)
        (self._plan,) = ax.plot([], [], color="#2ca02c", lw=2.0, zorder=4)
        self._ego = ax.fill([], [], color="#1f77b4", zorder=5)[0]
        self._obstacles: list = []
        self._text = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=9,
                             color="black", family="monospace",
                             bbox={"facecolor": "white", "alpha": 0.8, "lw": 0})

    def draw(self, *, state: np.ndarray, obstacles: np.ndarray, vehicle: VehicleParams,
             trail: list, plan: np.ndarray | None, time: float, v_ref: float) -> np.ndarray:
        """Frame (FRAME_PIXELS, FRAME_PIXELS, 3) uint8 centred on the ego."""
        track = self._track
        ex, ey = track.to_global(state[IX_S], state[IX_Y])
        self._ego.set_xy(ellipse_outline(ex, ey, state[IX_PSI], *vehicle.semi_axes))
        for patch in self._obstacles:
            patch.remove()
        self._obstacles = []
        for row in obstacles:
            ox, oy = track.to_global(row[IO_S], row[IO_Y])
            heading = float(track.heading(row[IO_S])) + row[IO_THETA]
            pts = ellipse_outline(ox, oy, heading, row[IO_A], row[IO_B])
            self._obstacles.append(self._ax.fill(pts[:, 0], pts[:, 1], color="#d62728",
                                                 alpha=0.85, zorder=5)[0])
        if trail:
            xy = np.asarray(trail)
            self._trail.set_data(xy[:, 0], xy[:, 1])
        else:
            self._trail.set_data([], [])
        if plan is not None and len(plan):
            xy = track.to_global(plan[:, IX_S], plan[:, IX_Y])
            self._plan.set_data(xy[:, 0], xy[:, 1])
        else:
            self._plan.set_data([], [])
        half = VIEW_SIZE / 2
        self._ax.set_xlim(ex - half, ex + half)
        self._ax.set_ylim(ey - half, ey + half)
        self._text.set_text(f"t {time:6.2f} s  v {state[IX_VX]:5.2f} m/s  v_ref {v_ref:4.1f}")
        self._canvas.draw()
        if self._human:
            self._canvas.flush_events()
        return np.asarray(self._canvas.buffer_rgba())[..., :3].copy()

    def close(self) -> None:
        """Release the figure."""
        if self._human:
            import matplotlib.pyplot as plt

            plt.close(self._fig)
