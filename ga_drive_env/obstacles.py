"""Elliptic obstacles in the curvilinear frame (docs/design.md §4, paper sec:GA_Constr).

An obstacle is an ellipse with a pose ``[s, y, theta]`` and a speed ``[v_s, v_y]`` in the
curvilinear frame of the track. It moves at constant speed along the road: the env moves
obstacles with :func:`propagate`, and the planner extrapolates the latest measurement over
its horizon the same way (paper: "obstacles' position ... obtained by assuming them moving
at constant speed").

Kernels see obstacles as a ``(K, NO)`` float64 array whose columns are the ``IO_*``
constants below, the layout of ``StepInfo["obstacles"]``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np

from ga_drive_env.kernels.obstacles import IO_A, IO_B, IO_S, IO_THETA, IO_VS, IO_VY, IO_Y, NO


@dataclass(frozen=True)
class EllipseObstacle:
    """One elliptic obstacle, moving at constant speed in the curvilinear frame."""

    s: float
    """Curvilinear abscissa of the centre [m], in [0, L) on a track of length L."""
    y: float
    """Lateral offset of the centre from the centreline, positive to the left [m]."""
    theta: float = 0.0
    """Heading of the ``a`` semi-axis relative to the road direction [rad]."""
    v_s: float = 0.0
    """Speed along the road, ds/dt [m/s]."""
    v_y: float = 0.0
    """Speed across the road, dy/dt [m/s]."""
    a: float = 2.0
    """Semi-axis along ``theta`` [m]."""
    b: float = 1.0
    """Semi-axis across ``theta`` [m]."""
    name: str = ""
    """Label used in error messages and plots."""

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name == "name":
                continue
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating,
                                                                 np.integer)):
                raise ValueError(
                    f"EllipseObstacle.{f.name} must be a real number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"EllipseObstacle.{f.name} must be finite, got {value!r}")
        for axis in ("a", "b"):
            value = getattr(self, axis)
            if value <= 0.0:
                raise ValueError(f"EllipseObstacle.{axis} must be > 0, got {value!r}")
        if not isinstance(self.name, str):
            raise ValueError(f"EllipseObstacle.name must be a str, got {self.name!r}")

    @property
    def label(self) -> str:
        """``name`` if set, else a description of the position, for messages."""
        return self.name or f"at s={self.s:g} m, y={self.y:g} m"


def as_array(obstacles: Sequence[EllipseObstacle]) -> np.ndarray:
    """Pack obstacles into the kernel layout.

    Args:
        obstacles: obstacles in any order; the row order follows it.

    Returns:
        (K, NO) float64 rows ``[s, y, theta, v_s, v_y, a, b]``, shape (0, NO) when empty.
    """
    out = np.empty((len(obstacles), NO), dtype=np.float64)
    for i, ob in enumerate(obstacles):
        out[i, IO_S] = ob.s
        out[i, IO_Y] = ob.y
        out[i, IO_THETA] = ob.theta
        out[i, IO_VS] = ob.v_s
        out[i, IO_VY] = ob.v_y
        out[i, IO_A] = ob.a
        out[i, IO_B] = ob.b
    return out


def check_on_track(obstacles: Sequence[EllipseObstacle], length: float,
                   road_width: float) -> None:
    """Reject obstacles whose centre is off the track (docs/design.md §13).

    Args:
        obstacles: the obstacles to check.
        length: lap length L [m]; ``s`` must lie in [0, L).
        road_width: full road width [m]; ``|y|`` must not exceed half of it.

    Raises:
        ValueError: naming the first offending obstacle and field, or a bad ``length`` /
            ``road_width``.
    """
    if not (math.isfinite(length) and length > 0.0):
        raise ValueError(f"length must be finite and > 0, got {length!r}")
    if not (math.isfinite(road_width) and road_width > 0.0):
        raise ValueError(f"road_width must be finite and > 0, got {road_width!r}")
    for i, ob in enumerate(obstacles):
        if not 0.0 <= ob.s < length:
            raise ValueError(
                f"obstacle {i} ({ob.label}) is off the track: EllipseObstacle.s must be in "
                f"[0, {length:g}) m, got {ob.s!r}")
        if abs(ob.y) > 0.5 * road_width:
            raise ValueError(
                f"obstacle {i} ({ob.label}) is off the track: |EllipseObstacle.y| must be "
                f"<= road_width/2 = {0.5 * road_width:g} m, got {ob.y!r}")
