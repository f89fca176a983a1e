"""The quality gate of a fitted track (docs/design.md §2.5): clear errors, not silent laps.

Each check raises a ``ValueError`` that says what is wrong and where (s, or x and y); a
:class:`QualityGate` field lifts the check where lifting it makes sense. The closing gap is
checked before the fit (:func:`ga_drive_env.tracks.fitting.fit_centreline`), the rest
after it (:func:`check_track`).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from ga_drive_env.tracks.fitting import FitReport
    from ga_drive_env.tracks.track import Track

CROSSING_SPACING = 0.25
"""Step of the polyline tested for self-intersection [m]."""


@dataclass(frozen=True)
class QualityGate:
    """What a fitted track must satisfy; each field names the check it sets or lifts."""

    max_closing_gap: float = 10.0
    """The points' last point must lie within this distance of the first (or within three
    median spacings of a sparse survey), else the path does not close [m]."""
    max_residual: float = 2.0
    """Largest root mean square distance of the points to the fitted centreline; ``inf``
    lifts the check [m]."""
    max_outlier_fraction: float = 0.1
    """Largest share of the points the fit may leave out as outliers [-]."""
    allow_crossing: bool = False
    """Accept a centreline that crosses itself (a figure-8 over a bridge)."""
    check_turn_radius: bool = True
    """Require every turn radius to exceed the road's half width on the inside of the turn
    (else the road edge folds over itself and the curvilinear frame is not unique there)."""
    allow_overlap: bool = False
    """Accept a road whose parts overlap: its edges cross (a hairpin whose legs run closer
    than the road is wide, two parts of the road closer than their widths)."""

    def __post_init__(self) -> None:
        for name in ("max_closing_gap", "max_residual"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value > 0.0):
                raise ValueError(f"QualityGate.{name} must be > 0, got {value!r}")
        if not 0.0 <= self.max_outlier_fraction <= 1.0:
            raise ValueError(f"QualityGate.max_outlier_fraction must be in [0, 1], got "
                             f"{self.max_outlier_fraction!r}")


def check_fit(report: FitReport, gate: QualityGate) -> None:
    """Raise if the fit's residual or its share of outliers is too large."""
    if report.rms_residual > gate.max_residual:
        raise ValueError(
            f"the fit's residual is {report.rms_residual:.2f} m rms (largest "
            f"{report.max_residual:.2f} m, at s = {report.max_residual_s:.1f} m), above "
            f"QualityGate.max_residual = {gate.max_residual:g} m: the points may not be in "
            f"driving order or may not be one lap; pass a larger max_residual to accept it")
    share = report.n_outliers / max(report.n_points, 1)
    if share > gate.max_outlier_fraction:
        raise ValueError(
            f"{report.n_outliers} of {report.n_points} points ({100 * share:.0f} %) are "
            f"outliers, more than QualityGate.max_outlier_fraction = "
            f"{gate.max_outlier_fraction:g}")


def check_track(track: Track, gate: QualityGate) -> None:
    """Raise if the centreline crosses, a turn is tighter than the road or two parts overlap."""
    if not gate.allow_crossing:
        check_crossing(track)
    if gate.check_turn_radius:
        check_turn_radius(track)
    if not (gate.allow_overlap or gate.allow_crossing):  # a crossing road overlaps, by design
        check_overlap(track)


def check_crossing(track: Track) -> None:
    """Raise if the centreline intersects itself: a loop, or a figure-8 (no net turn)."""
    import shapely
    from shapely.geometry import LinearRing, Polygon
    from shapely.validation import explain_validity

    n = min(max(int(math.ceil(track.length / CROSSING_SPACING)), 16), 400_000)
    s = np.arange(n) * (track.length / n)
    xy = track.position(s)
    if shapely.is_simple(LinearRing(xy)):
        return
    where = explain_validity(Polygon(xy))
    match = re.search(r"\[([-+0-9.eE]+) ([-+0-9.eE]+)\]", where)
    table = track.table()
    turning = (table.theta[-1] - table.theta[0]) / (2.0 * math.pi)
    kind = ("is a figure-8 (its heading turns by 0 over the lap)" if round(turning) == 0
            else "crosses itself")
    if match is None:
        raise ValueError(f"the centreline {kind} ({where}); pass "
                         "QualityGate(allow_crossing=True) if the road crosses on a bridge")
    x, y = float(match.group(1)), float(match.group(2))
    near = np.flatnonzero(np.hypot(xy[:, 0] - x, xy[:, 1] - y) < 4.0 * CROSSING_SPACING)
    groups = np.split(near, np.flatnonzero(np.diff(near) > 8) + 1) if len(near) else []
    s_at = ", ".join(f"{s[g[np.argmin(np.hypot(*(xy[g] - (x, y)).T))]]:.1f}" for g in groups)
    raise ValueError(
        f"the centreline {kind} at ({x:.2f}, {y:.2f}), s = {s_at} m; pass "
        "QualityGate(allow_crossing=True) if the road crosses itself on a bridge")


def check_turn_radius(track: Track) -> None:
    """Raise where a turn's radius is below the road's half width on its inside."""
    step = max(0.05, track.length / 200_000)
    s = np.concatenate((np.arange(0.0, track.length, step), track.s_knots[:-1] + 1e-9,
                        track.s_knots[1:] - 1e-9))
    kappa = track.curvature(s)
    left, right = track.half_widths(s)
    inner = np.where(kappa > 0.0, left, right)  # a left turn's inside is the left edge
    fold = np.abs(kappa) * inner
    worst = int(np.argmax(fold))
    if fold[worst] >= 1.0:
        x, y = track.position(s[worst])
        raise ValueError(
            f"a turn of radius {1.0 / abs(kappa[worst]):.2f} m at s = {s[worst]:.1f} m "
            f"({x:.2f}, {y:.2f}) is tighter than the road's half width on its inside, "
            f"{inner[worst]:.2f} m: the road edge folds over itself there; fit with a "
            f"larger ds, smoothing or min_radius, or pass QualityGate(check_turn_radius=False)")


def check_overlap(track: Track) -> None:
    """Raise if the road edges cross: two parts of the road closer than their widths.

    The edges are offset polylines every :data:`CROSSING_SPACING` of s; each must be simple
    and they must not meet. The error names where (x, y) and the s of both parts: the
    closest sample of the edge (or of each edge) to the crossing, the second one at least
    two road widths along the road from the first.
    """
    import shapely
    from shapely.geometry import LinearRing, Polygon
    from shapely.validation import explain_validity

    n = min(max(int(math.ceil(track.length / CROSSING_SPACING)), 16), 400_000)
    s = np.arange(n) * (track.length / n)
    left_w, right_w = track.half_widths(s)
    edges = {"left": track.to_global(s, left_w), "right": track.to_global(s, -right_w)}
    apart = 4.0 * float(max(left_w.max(), right_w.max())) + CROSSING_SPACING
    where = None
    for side, xy in edges.items():
        if not shapely.is_simple(LinearRing(xy)):
            match = re.search(r"\[([-+0-9.eE]+) ([-+0-9.eE]+)\]", explain_validity(Polygon(xy)))
            if match is None:
                raise ValueError(f"the road's {side} edge crosses itself: two parts of the road "
                                 f"are closer than their widths; pass "
                                 f"QualityGate(allow_overlap=True) to accept it")
            where = (side, side, float(match.group(1)), float(match.group(2)))
            break
    if where is None:
        meet = LinearRing(edges["left"]).intersection(LinearRing(edges["right"]))
        if meet.is_empty:
            return
        point = meet.representative_point()
        where = ("left", "right", point.x, point.y)
    first, second, x, y = where
    i = int(np.argmin(np.hypot(*(edges[first] - (x, y)).T)))
    d2 = np.hypot(*(edges[second] - (x, y)).T)
    if first == second:  # the other part: away along the road from the first
        along = np.abs((s - s[i] + 0.5 * track.length) % track.length - 0.5 * track.length)
        d2[along < apart] = np.inf
    j = int(np.argmin(d2))
    edge = f"{first} edge" if first == second else "left and right edges"
    raise ValueError(
        f"the road overlaps itself at ({x:.2f}, {y:.2f}): its {edge} at s = {s[i]:.1f} m and "
        f"s = {s[j]:.1f} m cross, so two parts of the road are closer than their widths (a "
        f"hairpin whose legs run too close, two streets side by side, or a turn tighter than "
        f"the road's half width where check_turn_radius is lifted); pass "
        f"QualityGate(allow_overlap=True) to accept it")
