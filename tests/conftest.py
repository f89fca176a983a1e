"""Shared fixtures.

Track fixtures: analytic centrelines with known answers (a circle, a stadium, a circle with
a road wide enough to turn round on) and the shipped urban lap with its raw survey. Track
fixtures are session-scoped: building them also compiles (or loads from cache) the CHS
kernels once per session.

Table fixtures: hand-built kernel track tables (``TrackTable``) with exact geometry, a
straight and a circle, for kernel and policy tests that need no spline; ``TableTrack`` wraps
one in the part of ``Track`` a policy uses, and ``step_info`` builds the ``info`` a policy
reads.

Optional extras: a test that needs one (``rl``, ``nmpc``, ``ray``, ``tracks``, ``video``,
``highway``) is marked ``@needs_extra("rl")``, or a module that imports one calls
``skip_without("rl")`` before that import; without the extra it skips with the reason of
:func:`planners.extras.missing_extra`, which names the extra and its install command.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from ga_drive_env.kernels.chs import TrackTable
from ga_drive_env.tracks.track import URBAN_LAP_SURVEY_CSV, Track
from planners.extras import missing_extra

# --- optional extras -----------------------------------------------------------------------


def needs_extra(extra: str) -> pytest.MarkDecorator:
    """Mark: skip the test (or ``pytest.param``) unless the modules of ``extra`` import."""
    reason = missing_extra(extra, "this test")
    return pytest.mark.skipif(reason is not None, reason=reason or "")


def skip_without(extra: str) -> None:
    """Skip the calling test, or at import the calling module, unless ``extra``'s modules import."""
    reason = missing_extra(extra, "this test")
    if reason is not None:
        pytest.skip(reason, allow_module_level=True)


# --- tracks --------------------------------------------------------------------------------

CIRCLE_RADIUS = 5.3
"""Radius of the circle fixture [m]: the urban lap's sharpest turn."""
STADIUM_STRAIGHT = 40.0
"""Length of each straight of the stadium fixture [m]."""
STADIUM_RADIUS = 10.0
"""Radius of the stadium fixture's two half circles [m]."""
WIDE_ROAD_RADIUS = 200.0
"""Radius of the wide-road circle fixture [m]."""
WIDE_ROAD_WIDTH = 80.0
"""Road width of the wide-road circle fixture [m]: a car can turn round without leaving it."""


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
def wide_road_track() -> Track:
    """A 200 m circle (counter-clockwise, s = 0 at (R, 0)) with a road 80 m wide."""
    return Track.from_points(circle_xy(WIDE_ROAD_RADIUS, 4000), name="wide_circle",
                             road_width=WIDE_ROAD_WIDTH)


@pytest.fixture(scope="session")
def urban_lap() -> Track:
    """The shipped urban lap (loaded from its knots)."""
    return Track.urban_lap()


@pytest.fixture(scope="session")
def urban_survey() -> np.ndarray:
    """(12000, 2) shipped raw survey points the urban lap was fitted to [m]."""
    return np.loadtxt(URBAN_LAP_SURVEY_CSV, delimiter=",", comments="#", skiprows=2)


# --- kernel track tables ---------------------------------------------------------------------


def straight_table(length: float = 1000.0, n: int = 2001) -> TrackTable:
    """An exactly straight road along +X: theta_c = kappa = 0 at ``n`` points over ``length``."""
    return TrackTable(length, length / (n - 1), np.zeros(n), np.zeros(n))


def circle_table(radius: float = 30.0, n: int = 4001) -> TrackTable:
    """An exact counter-clockwise circle from (R, 0): theta_c = s / R + pi / 2, kappa = 1 / R."""
    length = 2.0 * math.pi * radius
    s = np.linspace(0.0, length, n)
    return TrackTable(length, length / (n - 1), s / radius + 0.5 * math.pi,
                      np.full(n, 1.0 / radius))


class TableTrack:
    """The part of ``Track`` a policy uses (``length``, bounds, ``table()``) around a table."""

    def __init__(self, table: TrackTable, bounds: tuple[float, float] = (-1.75, 1.75)) -> None:
        self._table = table
        self.length = table.length
        self.bound_low, self.bound_high = bounds

    def table(self) -> TrackTable:
        return self._table


def step_info(state, obstacles: np.ndarray | None = None, v_ref: float = 8.0) -> dict:
    """The keys of ``StepInfo`` a model-based policy reads: state, obstacles (K, 7), v_ref."""
    return {"state": np.asarray(state, dtype=float),
            "obstacles": np.zeros((0, 7)) if obstacles is None else obstacles, "v_ref": v_ref}


@pytest.fixture(scope="session")
def make_straight_table() -> Callable[..., TrackTable]:
    """Factory ``(length=1000, n=2001) -> TrackTable`` of an exactly straight road."""
    return straight_table


@pytest.fixture(scope="session")
def make_circle_table() -> Callable[..., TrackTable]:
    """Factory ``(radius=30, n=4001) -> TrackTable`` of an exact circle."""
    return circle_table


@pytest.fixture(scope="session")
def make_table_track() -> Callable[..., TableTrack]:
    """Factory ``(table, bounds=(-1.75, 1.75)) -> TableTrack`` for policies."""
    return TableTrack


@pytest.fixture(scope="session")
def make_step_info() -> Callable[..., dict]:
    """Factory ``(state, obstacles=None, v_ref=8.0) -> info`` as a policy reads it."""
    return step_info
