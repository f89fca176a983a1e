"""Corners of a clean polyline rounded to a drivable radius (docs/design.md §2.2).

A polyline drawn rather than surveyed (OpenStreetMap ways, CAD, a centreline resampled
every 0.5 m) turns at its corners within one point spacing: the paper's fit follows it into
a radius of about a metre, which no car drives and the quality gate refuses. Smoothing by
the noise level cannot help, as there is none. :func:`round_corners` finds the corners from
the geometry and replaces each by a circular fillet of ``min_radius``, tangent to the lines
before and after it, leaving every other point as it is:

1. **Detection.** At every point the circle through it and the points ``min_radius / 2``
   before and after it along the polyline (linear interpolation) is measured; points where
   that circle's radius is below ``min_radius`` are tight, and a run of consecutive tight
   points is one corner. A chord of ``min_radius / 2`` sees a corner of 30 degrees or more
   at a single point; smaller kinks the fit rounds by itself (to ``ds / angle``).
2. **Fillet.** The line into the corner is first the chord over ``min_radius`` before its
   first tight point, the line out the chord after its last; the fillet tangent to both,
   its curvature ramping up to ``1 / min_radius`` and back (:func:`_fillet`), starts its
   tangent length T before their intersection. Then (:data:`REFINE_PASSES`) each line is
   the chord over ``min_radius / 2`` of the polyline just before where the fillet leaves it
   (after where it rejoins it) and the ends move to where the fillet is tangent to them, so
   that it follows streets that bend into a corner. The points between are replaced by
   points on the lines and the fillet, at the polyline's median spacing. Two corners whose
   fillets would overlap (an intersection digitised as a few kinks) are one corner, from
   the first's line in to the second's line out.

The fit rounds clean points (noise per axis at most :data:`CLEAN_NOISE`) before anything
else, and a survey's points after smoothing them (:mod:`ga_drive_env.tracks.smoothing`: the
noise sets the smoothing, and the smoothed curve, clean, is rounded where it is still too
tight). A polyline tight everywhere (a small ring) has no straights to round onto and is
left as it is, for the quality gate to judge.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

DEFAULT_MIN_RADIUS = 5.0
"""Default fillet radius of a clean polyline's corners [m]: the procedural roads' smallest
radius, about the urban lap's sharpest (5.3 m), above the half width of a 10 m road."""
CLEAN_NOISE = 0.005
"""Noise per axis up to which points are a drawn polyline whose corners are rounded [m]
(coordinates rounded to 1e-7 degrees, OSM's precision, have 3 mm)."""
RAMP_LENGTH = 4.0
"""Length of each of a fillet's curvature ramps (from 0 to ``1 / min_radius`` and back):
the paper's knot spacing, which a CHS follows (a circular arc's jump in curvature makes a
4 m CHS overshoot it by 20-30 %) [m]."""
REFINE_PASSES = 4
"""Passes that move a fillet's ends to where it is tangent to the polyline [-]."""
LINE_CHORDS = 2.0
"""The first lines into and out of a corner are chords of this many detection chords [-]."""
TABLE_STEP = 0.005
"""Step of the integration of a fillet's heading into points [m]."""
MIN_TURN_DEG = 20.0
"""Smallest turn of a corner a fillet rounds: below, its lines are near parallel (an S-bend,
a jog) [deg]."""
MAX_TURN_DEG = 170.0
"""Largest turn of one corner that a fillet tangent to its two lines can round [deg]."""
MAX_JOIN_DEG = 30.0
"""Largest kink where a fillet's path joins the polyline: more, and the polyline is not
straight along the fillet's lines (the streets bend into the corner) [deg]."""


class RoundedCorner(NamedTuple):
    """One corner of the polyline replaced by a fillet (:attr:`FitReport.corners`)."""

    s: float
    """Abscissa on the fitted centreline of the point the fillet moved farthest [m]."""
    x: float
    """That point's x [m]."""
    y: float
    """That point's y [m]."""
    turn_deg: float
    """Signed turn of the corner, positive to the left [deg]."""
    original_radius: float
    """Smallest radius of the circle through three consecutive points of the corner [m]."""
    radius: float
    """Radius of the fillet that replaced it [m]."""
    fitted_radius: float
    """Smallest radius of the fitted centreline between the fillet's ends [m] (a CHS of
    4 m knots overshoots a fillet's curvature: 3.4 m for a 5 m fillet of 135 degrees)."""
    displacement: float
    """Largest distance of a replaced point to the fillet [m]."""


class Rounding(NamedTuple):
    """What :func:`round_corners` returns."""

    points: np.ndarray
    """(M, 2) the polyline with its corners rounded [m]."""
    source: np.ndarray
    """(M,) index into the given points of each point, -1 for a point of a fillet."""
    corners: tuple[RoundedCorner, ...]
    """The corners rounded, in driving order; ``s`` is the polyline's arc length here and
    ``fitted_radius`` NaN (the fit sets both)."""
    ends: np.ndarray
    """(len(corners), 2, 2) where each fillet's path leaves and rejoins the polyline [m]."""


def round_corners(xy: np.ndarray, min_radius: float) -> Rounding:
    """Replace the corners of the closed polyline ``xy`` (N, 2) tighter than ``min_radius``.

    Args:
        xy: distinct points in driving order, the closing point not repeated [m].
        min_radius: fillet radius [m], > 0.

    Raises:
        ValueError: a corner turning by less than :data:`MIN_TURN_DEG` or more than
            :data:`MAX_TURN_DEG`, or two corners too close together to fit their fillets
            that do not make one such corner, naming where and the option to change.
    """
    n = len(xy)
    closed = np.vstack((xy, xy[:1]))
    arc = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(closed, axis=0).T))))
    length = float(arc[-1])
    chord = 0.5 * min_radius

    def at(s: np.ndarray | float) -> np.ndarray:
        s = np.mod(s, length)
        return np.column_stack((np.interp(s, arc, closed[:, 0]),
                                np.interp(s, arc, closed[:, 1])))

    tight = _circle_radius(at(arc[:-1] - chord), xy, at(arc[:-1] + chord)) < min_radius
    if not tight.any() or tight.all():
        return Rounding(xy, np.arange(n), (), np.zeros((0, 2, 2)))
    first = _middle_of_longest_straight(tight)  # runs do not wrap from here
    order = np.roll(np.arange(n), -first)
    flags = tight[order]
    edges = np.diff(np.concatenate(([0], flags.astype(np.int8), [0])))
    runs = list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1, strict=True))
    spacing = float(np.median(np.diff(arc)))
    s_rolled = np.mod(arc[order] - arc[first], length)

    def fillet_of(a: int, b: int) -> _Piece:
        """The fillet replacing tight points a..b (indices in the rolled order)."""
        p_a, p_b = xy[order[a]], xy[order[b]]
        u_in = _unit(p_a - at(arc[order[a]] - LINE_CHORDS * chord)[0])
        u_out = _unit(at(arc[order[b]] + LINE_CHORDS * chord)[0] - p_b)
        s_from, s_to = s_rolled[a], s_rolled[b]
        ends = np.array([p_a, p_b])
        for refine in range(REFINE_PASSES + 1):
            turn, fillet = _turn_and_fillet(u_in, u_out, min_radius)
            if fillet is None:
                return _Piece(a, turn, 0.0, 0.0, np.zeros((0, 2)), None, np.zeros((2, 2)))
            tangent = fillet[2]
            vertex = _vertex(ends, u_in, u_out)
            if refine == REFINE_PASSES:
                break
            # the fillet's ends move to where it is tangent to the lines, and the lines
            # become the polyline's chords just outside them
            s_from += float((vertex - ends[0]) @ u_in) - tangent
            s_to -= float((ends[1] - vertex) @ u_out) - tangent
            s_from, s_to = min(s_from, s_rolled[a]), max(s_to, s_rolled[b])
            ends = at(arc[first] + np.array([s_from, s_to]))
            u_in = _unit(ends[0] - at(arc[first] + s_from - chord)[0])
            u_out = _unit(at(arc[first] + s_to + chord)[0] - ends[1])
        t_in, t_out = vertex - tangent * u_in, vertex + tangent * u_out
        if _kinked(ends[0], t_in, u_in, spacing) or _kinked(t_out, ends[1], u_out, spacing):
            return _Piece(a, turn, 0.0, 0.0, np.zeros((0, 2)), None, np.zeros((2, 2)))
        lines = (ends[0], t_in, t_out, ends[1], u_in, fillet)
        path = _fillet_path(*lines, spacing)
        inside = (s_rolled > s_from) & (s_rolled < s_to)
        if not inside.any():  # the fillet starts and ends on its tight points
            inside[a:b + 1] = True
        replaced = xy[order[inside]]
        dense = _fillet_path(*lines, 0.01)
        dist = np.sqrt(((replaced[:, None, :] - dense[None, :, :]) ** 2).sum(axis=2)).min(1)
        worst = int(np.argmax(dist))
        idx = np.arange(a, b + 1)
        original = _circle_radius(xy[order[idx - 1]], xy[order[idx]],
                                  xy[order[(idx + 1) % n]]).min()
        corner = RoundedCorner(float(s_rolled[inside][worst]), float(replaced[worst, 0]),
                               float(replaced[worst, 1]), math.degrees(turn), float(original),
                               float(min_radius), math.nan, float(dist[worst]))
        return _Piece(a, turn, s_from, s_to, path, corner, ends)

    pieces: list[_Piece] = []
    for a, b in runs:
        piece = fillet_of(a, b)
        if piece.corner is None:
            p = xy[order[a]]
            raise ValueError(
                f"the corner at ({p[0]:.2f}, {p[1]:.2f}) turns by {math.degrees(piece.turn):.0f} "
                f"degrees, which no fillet tangent to the lines before and after it rounds "
                f"(it must turn by {MIN_TURN_DEG:g}-{MAX_TURN_DEG:g}, and the polyline run "
                f"straight along them: an S-bend, a U-turn, or a bend into the corner, tighter "
                f"than min_radius = {min_radius:g} m); pass smoothing > 0, a smaller "
                f"min_radius, or min_radius=0 to fit the points as they are")
        while pieces and piece.s_from <= pieces[-1].s_to:  # fillets overlap: one corner
            merged = fillet_of(pieces[-1].start, b)
            if merged.corner is None:
                raise _too_close(pieces[-1].corner, piece.corner, min_radius)
            pieces.pop()
            piece = merged
        if piece.s_from <= 0.0 or piece.s_to >= length:
            c = piece.corner
            raise ValueError(
                f"the fillet of the corner at ({c.x:.2f}, {c.y:.2f}) for min_radius = "
                f"{min_radius:g} m would reach past the middle of the polyline's longest "
                f"straight; pass a smaller min_radius, or min_radius=0 to fit the points as "
                f"they are")
        pieces.append(piece)
    out_points, out_source = [], []
    k = 0
    for _, _, s_from, s_to, path, _, _ in pieces:
        keep = np.arange(k, n)[s_rolled[k:] <= s_from]
        out_points += [xy[order[keep]], path]
        out_source += [order[keep], np.full(len(path), -1)]
        k = int(np.searchsorted(s_rolled, s_to, side="right"))
    out_points.append(xy[order[k:]])
    out_source.append(order[k:])
    points, source = np.vstack(out_points), np.concatenate(out_source)
    # start where the given points start, or at the first point kept after it
    shift = int(np.argmin(np.where(source >= 0, source, n)))
    pieces.sort(key=lambda piece: (piece.corner.s + arc[first]) % length)
    corners = tuple(p.corner._replace(s=float((p.corner.s + arc[first]) % length))
                    for p in pieces)
    return Rounding(np.roll(points, -shift, axis=0), np.roll(source, -shift), corners,
                    np.array([p.ends for p in pieces]))


class _Piece(NamedTuple):
    """A fillet of :func:`round_corners`, in the rolled order's arc length."""

    start: int
    """Index of its first tight point in the rolled order."""
    turn: float
    """Turn between the lines in and out [rad]."""
    s_from: float
    """Where the fillet's path leaves the polyline [m]."""
    s_to: float
    """Where it rejoins it [m]."""
    path: np.ndarray
    """(M, 2) the points replacing those between [m]."""
    corner: RoundedCorner | None
    """None if the turn is outside [MIN_TURN_DEG, MAX_TURN_DEG] or the path would join the
    polyline with a kink over MAX_JOIN_DEG (and the rest is empty)."""
    ends: np.ndarray
    """(2, 2) the points at s_from and s_to [m]."""


def _middle_of_longest_straight(tight: np.ndarray) -> int:
    """Index of the middle of the longest cyclic run of points that are not tight."""
    n = len(tight)
    start = int(np.argmax(tight))  # a tight point: runs of the others do not wrap from it
    loose = ~np.roll(tight, -start)
    edges = np.diff(np.concatenate(([0], loose.astype(np.int8), [0])))
    begins, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    k = int(np.argmax(ends - begins))
    return (start + (begins[k] + ends[k] - 1) // 2) % n


def _too_close(a: RoundedCorner, b: RoundedCorner, min_radius: float) -> ValueError:
    return ValueError(
        f"the corners at ({a.x:.2f}, {a.y:.2f}) and ({b.x:.2f}, {b.y:.2f}) are too close "
        f"together for fillets of min_radius = {min_radius:g} m; pass a smaller min_radius, "
        f"or min_radius=0 to fit the points as they are")


def _turn_and_fillet(u_in: np.ndarray, u_out: np.ndarray, radius: float
                     ) -> tuple[float, tuple[np.ndarray, np.ndarray, float] | None]:
    """Turn [rad] from direction u_in to u_out, and its fillet.

    The fillet is None outside the turns :data:`MIN_TURN_DEG` to :data:`MAX_TURN_DEG`.
    """
    turn = math.atan2(u_in[0] * u_out[1] - u_in[1] * u_out[0], float(u_in @ u_out))
    if not MIN_TURN_DEG <= abs(math.degrees(turn)) <= MAX_TURN_DEG:
        return turn, None
    return turn, _fillet(turn, radius)


def _vertex(ends: np.ndarray, u_in: np.ndarray, u_out: np.ndarray) -> np.ndarray:
    """Where the line through ends[0] along u_in meets the line through ends[1] along u_out."""
    cross = u_in[0] * u_out[1] - u_in[1] * u_out[0]
    gap = ends[1] - ends[0]
    return ends[0] + (gap[0] * u_out[1] - gap[1] * u_out[0]) / cross * u_in


def _kinked(a: np.ndarray, b: np.ndarray, u: np.ndarray, spacing: float) -> bool:
    """Whether the line from a to b leaves direction u by more than MAX_JOIN_DEG."""
    return math.dist(a, b) > 0.5 * spacing and float(_unit(b - a) @ u) < math.cos(
        math.radians(MAX_JOIN_DEG))


def _unit(v: np.ndarray) -> np.ndarray:
    return v / math.hypot(*v)


def _circle_radius(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Radius of the circle through points a, b, c (each (N, 2)) [m]; inf when collinear."""
    ab, bc, ca = (np.hypot(*(q - p).T) for p, q in ((a, b), (b, c), (c, a)))
    twice_area = np.abs((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1])
                        - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(twice_area > 0.0, ab * bc * ca / (2.0 * twice_area), np.inf)


def _fillet(turn: float, radius: float) -> tuple[np.ndarray, np.ndarray, float]:
    """A fillet turning by ``turn`` [rad] from heading 0 at the origin, its tangent length.

    Its curvature rises from 0 to ``1 / radius`` along a cosine ramp of ``RAMP_LENGTH``
    (shorter if the turn is small), stays there and falls back alike.

    Returns:
        Arc length (M,) and points (M, 2) every :data:`TABLE_STEP` or less [m], and the
        distance T from the corner's vertex to either end, along its line [m].
    """
    bend = radius * abs(turn)  # arc length at full curvature the turn would need
    ramp = min(RAMP_LENGTH, bend)
    total = bend + ramp
    sigma = np.linspace(0.0, total, max(int(math.ceil(total / TABLE_STEP)), 2) + 1)
    up = np.clip(sigma, 0.0, ramp)
    down = np.clip(sigma - (total - ramp), 0.0, ramp)

    def ramp_turn(x: np.ndarray, sign: float) -> np.ndarray:
        """Integral over [0, x] of the ramp's curvature, 0.5 (1 -+ cos(pi x / ramp))."""
        return 0.5 * (x - sign * ramp / math.pi * np.sin(math.pi * x / ramp))

    held = np.clip(sigma - ramp, 0.0, total - 2.0 * ramp)
    theta = np.sign(turn) / radius * (ramp_turn(up, 1.0) + held + ramp_turn(down, -1.0))
    step = np.diff(sigma)
    mid = 0.5 * (theta[1:] + theta[:-1])
    xy = np.vstack(([0.0, 0.0], np.cumsum(np.column_stack((np.cos(mid), np.sin(mid)))
                                          * step[:, None], axis=0)))
    tangent = math.hypot(*xy[-1]) / (2.0 * math.cos(0.5 * turn))
    return sigma, xy, tangent


def _fillet_path(start: np.ndarray, t_in: np.ndarray, t_out: np.ndarray, end: np.ndarray,
                 u_in: np.ndarray, fillet: tuple[np.ndarray, np.ndarray, float],
                 spacing: float) -> np.ndarray:
    """Points strictly between ``start`` and ``end``: line, fillet, line, <= spacing apart."""
    sigma, curve, _ = fillet
    rot = np.array([[u_in[0], -u_in[1]], [u_in[1], u_in[0]]])
    curve = t_in + curve @ rot.T
    lengths = np.array([math.dist(start, t_in), sigma[-1], math.dist(t_out, end)])
    total = float(lengths.sum())
    m = max(int(math.ceil(total / spacing)), 1)
    s = np.arange(1, m) * (total / m)
    out = np.empty((len(s), 2))
    line_in, line_out = s < lengths[0], s > lengths[0] + lengths[1]
    on_curve = ~(line_in | line_out)
    out[line_in] = start + np.outer(s[line_in] / max(lengths[0], 1e-300), t_in - start)
    along = s[on_curve] - lengths[0]
    out[on_curve] = np.column_stack((np.interp(along, sigma, curve[:, 0]),
                                     np.interp(along, sigma, curve[:, 1])))
    w = (s[line_out] - lengths[0] - lengths[1]) / max(lengths[2], 1e-300)
    out[line_out] = t_out + np.outer(w, end - t_out)
    return out
