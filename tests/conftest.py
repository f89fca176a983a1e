"""Shared fixtures.

Track fixtures: analytic centrelines with known answers (a circle, a stadium) and the
shipped urban lap with its raw survey. Track fixtures are session-scoped: building them
also compiles (or loads from cache) the CHS kernels once per session.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from ga_drive_env.tracks.track import URBAN_LAP_SURVEY_CSV, Track

# --- tracks --------------------------------------------------------------------------------

CIRCLE_RADIUS = 5.3
"""Radius of the circle fixture [m]: the urban lap's sharpest turn."""
STADIUM_STRAIGHT = 40.0
"""Length of each straight of the stadium fixture [m]."""
STADIUM_RADIUS = 10.0
"""Radius of the stadium fixture's two half circles [m]."""


def circle_xy(radius: float, n: int = 2000) -> np.ndarray:
    """(n, 2) points of a counter-clockwise circle about the origin, from (radius, 0)."""
    a = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    return radius * np.column_stack((np.cos(a), np.sin(a)))


def stadium_xy(straight: float, radius: float, spacing: float = 0.05) -> np.ndarray:
    """Counter-clockwise stadium: bottom straight from (0, 0) along +x, then half circles.

    Returns:
        (n, 2) points every ``spacing`` metres of arc length, from the origin.
    """
    length = 2.0 * straight + 2.0 * math.pi * radius
    s = np.arange(0.0, length, spacing)
    arc = math.pi * radius
    xy = np.empty((len(s), 2))
    for i, si in enumerate(s):
        if si < straight:  # bottom straight, heading +x
            xy[i] = (si, 0.0)
        elif si < straight + arc:  # right half circle, centre (straight, radius)
            a = (si - straight) / radius - 0.5 * math.pi
            xy[i] = (straight + radius * math.cos(a), radius + radius * math.sin(a))
        elif si < 2.0 * straight + arc:  # top straight, heading -x
            xy[i] = (straight - (si - straight - arc), 2.0 * radius)
        else:  # left half circle, centre (0, radius)
            a = (si - 2.0 * straight - arc) / radius + 0.5 * math.pi
            xy[i] = (radius * math.cos(a), radius + radius * math.sin(a))
    return xy


@pytest.fixture(scope="session")
def circle_radius() -> float:
    """Radius of :func:`circle_track` [m]."""
    return CIRCLE_RADIUS


@pytest.fixture(scope="session")
def stadium_size() -> tuple[float, float]:
    """Straight length and half-circle radius of :func:`stadium_track` [m]."""
    return STADIUM_STRAIGHT, STADIUM_RADIUS


@pytest.fixture(scope="session")
def make_circle_xy() -> Callable[..., np.ndarray]:
    """Factory ``(radius, n=2000) -> (n, 2)`` counter-clockwise circle points from (R, 0)."""
    return circle_xy


@pytest.fixture(scope="session")
def make_stadium_xy() -> Callable[..., np.ndarray]:
    """Factory ``(straight, radius, spacing=0.05) -> (n, 2)`` stadium points."""
    return stadium_xy


@pytest.fixture(scope="session")
def circle_track() -> Track:
    """CHS fitted (ds = 4 m) to 2000 exact points of a 5.3 m circle, s = 0 at (R, 0)."""
    return Track.from_points(circle_xy(CIRCLE_RADIUS), name="circle")


@pytest.fixture(scope="session")
def stadium_track() -> Track:
    """CHS fitted to a 40 m straight / 10 m radius stadium, s = 0 at the origin."""
    return Track.from_points(stadium_xy(STADIUM_STRAIGHT, STADIUM_RADIUS), name="stadium")


@pytest.fixture(scope="session")
def urban_lap() -> Track:
    """The shipped urban lap (loaded from its knots)."""
    return Track.urban_lap()


@pytest.fixture(scope="session")
def urban_survey() -> np.ndarray:
    """(12000, 2) shipped raw survey points the urban lap was fitted to [m]."""
    return np.loadtxt(URBAN_LAP_SURVEY_CSV, delimiter=",", comments="#", skiprows=2)
