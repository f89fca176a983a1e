"""Procedural urban roads: a closed street circuit around a city block, drawn from a seed.

A road is drawn in four steps, every draw from ``numpy.random.default_rng([seed, attempt])``
(PCG64, the same numbers on any machine):

1. **Block.** A union of grid cells of one of :data:`SHAPES` (a rectangle, L, T, U, Z,
   steps or a cross; mirrored and turned by a multiple of 90 degrees), with column widths
   and row heights drawn so that the block's perimeter is a lap length drawn in
   [:data:`LAP_MIN`, :data:`LAP_MAX`] and no cell is narrower than :data:`CELL_MIN`: an
   orthogonal polygon with convex and concave corners, long and short sides.
2. **Chicanes and S-bends.** Each side longer than :data:`FEATURE_MIN_SIDE` gets, with
   probability :data:`FEATURE_PROBABILITY` each, a chicane (the road steps sideways by
   :data:`OFFSET_RANGE` and back) or an S-bend (it steps sideways and stays there; the next
   side absorbs the step), with ramps of :data:`RAMP_RANGE` along the side.
3. **Fillets.** Every corner becomes a circular arc of a radius drawn in [:data:`RADIUS_MIN`,
   :data:`RADIUS_MAX`], capped so that each side keeps a straight of :data:`MIN_STRAIGHT`.
4. **Road.** Half the roads have a constant width drawn in :data:`WIDTH_RANGE`; the others
   have left and right widths drawn per side in :data:`SIDE_WIDTH_RANGE` at nodes every
   :data:`WIDTH_NODE_SPACING`, linear in s between them.

The centreline is lines and arcs, computed analytically in Python float arithmetic with the
sines, cosines and arctangents of :mod:`ga_drive_env.tracks.portable_math` (neither libm's,
which glibc picks by CPU, nor numpy's), so a seed gives the same road bit for bit on any
machine. The track's
knots are on it, with its exact unit tangents, at every piece's ends and at most
:data:`KNOT_SPACING` (:data:`ARC_KNOT_SPACING` on an arc) apart inside a piece, so each CHS
segment spans one line or one arc;
``s`` is the centreline's arc length, 0 in the middle of the longest straight, driven
counter-clockwise. The road must then pass the quality gate (no crossing, every radius above
the inner half width) and keep :data:`MIN_CLEARANCE` between parts of the road that are not
neighbours along it; a draw that fails this, or ends outside the length range, is redrawn
from the next sub-stream ``[seed, attempt + 1]`` and the reason logged (``logging`` INFO).
"""

from __future__ import annotations

import dataclasses
import logging
import math
from functools import lru_cache
from typing import NamedTuple

import numpy as np
from scipy.spatial import cKDTree

from ga_drive_env.tracks import quality
from ga_drive_env.tracks.portable_math import atan, sin_cos
from ga_drive_env.tracks.quality import QualityGate
from ga_drive_env.tracks.track import DEFAULT_MARGIN, Track

logger = logging.getLogger(__name__)

SEED_MAX = 2**31 - 1
"""Largest seed accepted (seeds are ints in [0, SEED_MAX])."""
PREFIX = "procedural:"
"""Track names and :func:`ga_drive_env.tracks.track.load_track` specs: ``procedural:<seed>``."""
LAP_MIN = 250.0
"""Shortest lap [m]."""
LAP_MAX = 1500.0
"""Longest lap [m]."""
CELL_MIN = 30.0
"""Narrowest grid cell of a block (the shortest side of the polygon before its features) [m]."""
CELL_RATIO = 3.0
"""Largest ratio of two drawn cell sizes of a block (before the scale to the lap length) [-]."""
RADIUS_MIN = 5.0
"""Smallest corner radius of the centreline [m]."""
RADIUS_MAX = 30.0
"""Largest corner radius drawn [m]."""
MIN_STRAIGHT = 1.0
"""Shortest straight left between two fillets [m]."""
FEATURE_MIN_SIDE = 90.0
"""Sides at least this long may get a chicane or an S-bend [m]."""
FEATURE_PROBABILITY = 0.25
"""Chance of a chicane, and separately of an S-bend, on such a side [-]."""
OFFSET_RANGE = (2.5, 5.0)
"""Sideways step of a chicane or an S-bend [m]."""
RAMP_RANGE = (10.0, 20.0)
"""Length along the side of each ramp of a chicane or an S-bend [m]."""
PLATEAU_RANGE = (5.0, 30.0)
"""Length of a chicane's stepped-out part [m]."""
FEATURE_END_GAP = 35.0
"""Shortest distance from a chicane or an S-bend to either end of its side [m]."""
WIDTH_RANGE = (5.5, 8.0)
"""Full width of a road of constant width [m]."""
SIDE_WIDTH_RANGE = (2.75, 4.0)
"""Distance from the centreline to either edge of a road of varying width [m]."""
WIDTH_NODE_SPACING = (60.0, 200.0)
"""Range of the spacing of a varying road's width nodes along s [m]."""
KNOT_SPACING = 4.0
"""Largest distance between two knots of the track along a straight (the paper's ds) [m]."""
ARC_KNOT_SPACING = 1.0
"""Largest distance between two knots along an arc [m]: a CHS segment over an arc of angle
a overshoots its curvature by about a^2 / 12 (0.3 % for 1 m of a 5 m radius)."""
SAMPLE_SPACING = 1.0
"""Largest spacing of :attr:`ProceduralRoad.samples` along the centreline [m]."""
MIN_CLEARANCE = 12.0
"""Least distance between two centreline points more than :data:`CLEARANCE_ARC` apart
along the road (a road edge 4 m out each way leaves 4 m between the roads) [m]."""
CLEARANCE_ARC = 40.0
"""Points closer than this along the road are neighbours, not another part of it [m]."""
MAX_ATTEMPTS = 100
"""Most draws per seed before giving up (seeds 0-999 need at most 2)."""

SHAPES = {  # filled cells, rows from the bottom
    "rectangle": ("#",),
    "L": ("#.", "##"),
    "T": (".#.", "###"),
    "U": ("#.#", "###"),
    "Z": ("##.", ".##"),
    "steps": ("#..", "##.", "###"),
    "cross": (".#.", "###", ".#."),
}
"""Block shapes: grid cells (``#`` filled) whose union's boundary is the road before fillets."""


class _Redraw(Exception):
    """A draw that does not make a valid road; the message is the reason."""


class Piece(NamedTuple):
    """A line (``curvature`` 0) or a circular arc of the centreline."""

    x: float
    """Start point x [m]."""
    y: float
    """Start point y [m]."""
    ux: float
    """Unit tangent at the start, x [-]."""
    uy: float
    """Unit tangent at the start, y [-]."""
    length: float
    """Arc length [m]."""
    curvature: float
    """Signed curvature [1/m], positive turning left."""

    def at(self, sigma: float) -> tuple[float, float, float, float]:
        """Point x, y [m] and unit tangent x, y [-] at ``sigma`` [m] from the piece's start.

        On an arc, the start tangent turned by ``a = curvature * sigma``: the point is
        ``p0 + (sin a * u0 + (1 - cos a) * n0) / curvature``, with ``1 - cos a = 2 sin^2(a/2)``
        (no cancellation) and ``n0`` the start normal, to the left.
        """
        k, ux, uy = self.curvature, self.ux, self.uy
        if k == 0.0:
            return self.x + sigma * ux, self.y + sigma * uy, ux, uy
        sin_a, cos_a = sin_cos(k * sigma)
        sin_half = sin_cos(0.5 * k * sigma)[0]
        along, across = sin_a / k, 2.0 * sin_half * sin_half / k
        return (self.x + along * ux - across * uy, self.y + along * uy + across * ux,
                cos_a * ux - sin_a * uy, cos_a * uy + sin_a * ux)


class ProceduralRoad(NamedTuple):
    """What :func:`generate` draws for a seed."""

    track: Track
    """The road (name ``procedural:<seed>``)."""
    shape: str
    """Block shape, a key of :data:`SHAPES`."""
    pieces: tuple[Piece, ...]
    """The analytic centreline from s = 0, in driving order."""
    samples: np.ndarray
    """(N, 2) points of the analytic centreline at most :data:`SAMPLE_SPACING` apart [m]."""
    n_chicanes: int
    """Chicanes on the road."""
    n_s_bends: int
    """S-bends on the road."""
    redraws: tuple[str, ...]
    """Why each earlier draw of this seed was redrawn, in order (empty: the first draw)."""


def check_seed(seed: object) -> int:
    """``seed`` as an int, or a ValueError naming it, its range and its value."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not (
            0 <= seed <= SEED_MAX):
        raise ValueError(f"seed must be an int in [0, {SEED_MAX}], got {seed!r}")
    return int(seed)


def seed_of(spec: str) -> int | None:
    """The seed of a ``procedural:<seed>`` spec; None for another spec.

    Raises:
        ValueError: a ``procedural:`` spec whose seed is not an int in [0, :data:`SEED_MAX`].
    """
    if not spec.startswith(PREFIX):
        return None
    text = spec.removeprefix(PREFIX)
    if not (text.isascii() and text.isdecimal()) or int(text) > SEED_MAX:
        raise ValueError(f"track {spec!r}: seed must be an int in [0, {SEED_MAX}], got "
                         f"{text!r}")
    return int(text)


def procedural_track(seed: int) -> Track:
    """The procedural road of ``seed`` (an int in [0, :data:`SEED_MAX`]), cached per seed."""
    return generate(seed).track


@lru_cache(maxsize=64)
def _generate(seed: int) -> ProceduralRoad:
    redraws = []
    for attempt in range(MAX_ATTEMPTS):
        try:
            return _draw(seed, np.random.default_rng([seed, attempt]))._replace(
                redraws=tuple(redraws))
        except _Redraw as why:
            logger.info("procedural:%d draw %d redrawn: %s", seed, attempt, why)
            redraws.append(str(why))
    raise RuntimeError(f"procedural:{seed}: no valid road in {MAX_ATTEMPTS} draws; last: "
                       f"{redraws[-1]}")


def generate(seed: int) -> ProceduralRoad:
    """Draw the road of ``seed``: the same road, bit for bit, in any process on any CPU.

    Raises:
        ValueError: ``seed`` not an int in [0, :data:`SEED_MAX`].
    """
    return _generate(check_seed(seed))


def _draw(seed: int, rng: np.random.Generator) -> ProceduralRoad:
    shape = list(SHAPES)[int(rng.integers(len(SHAPES)))]
    corners = _block(SHAPES[shape], rng)
    corners, n_chicanes, n_s_bends = _features(corners, rng)
    pieces = _fillet(corners, rng)
    length = math.fsum(p.length for p in pieces)
    if not LAP_MIN <= length <= LAP_MAX:
        raise _Redraw(f"lap of {length:.1f} m outside [{LAP_MIN:g}, {LAP_MAX:g}] m")
    pieces = _start_on_longest_straight(pieces)
    s_samples, samples, _, _ = _sample(pieces, SAMPLE_SPACING, SAMPLE_SPACING)
    _check_clearance(s_samples, samples, length)
    track, piece_of_knot = _track(f"{PREFIX}{seed}", pieces, rng)
    try:
        quality.check_track(track, QualityGate())
    except ValueError as exc:
        raise _Redraw(f"quality gate: {exc}") from None
    track = dataclasses.replace(track, fit_hausdorff=_deviation(track, pieces, piece_of_knot))
    return ProceduralRoad(track, shape, tuple(pieces), samples, n_chicanes, n_s_bends, ())


def _block(rows: tuple[str, ...], rng: np.random.Generator) -> list[tuple[float, float]]:
    """The corners (counter-clockwise) of a drawn block of cells ``rows``, turned at random."""
    cells = {(i, j) for j, row in enumerate(rows) for i, c in enumerate(row) if c == "#"}
    if rng.integers(2):  # mirror
        cells = {(-i, j) for i, j in cells}
    for _ in range(int(rng.integers(4))):  # quarter turns
        cells = {(-j, i) for i, j in cells}
    i0, j0 = min(i for i, _ in cells), min(j for _, j in cells)
    cells = {(i - i0, j - j0) for i, j in cells}
    nx, ny = max(i for i, _ in cells) + 1, max(j for _, j in cells) + 1
    grid = _boundary(cells)  # in grid-line indices
    widths = rng.uniform(1.0, CELL_RATIO, nx)
    heights = rng.uniform(1.0, CELL_RATIO, ny)
    xs = np.concatenate(([0.0], np.cumsum(widths)))
    ys = np.concatenate(([0.0], np.cumsum(heights)))
    unit = [(float(xs[i]), float(ys[j])) for i, j in grid]
    perimeter = math.fsum(_distance(unit[k - 1], unit[k]) for k in range(len(unit)))
    shortest = min(float(widths.min()), float(heights.min()))
    low = max(LAP_MIN, perimeter * CELL_MIN / shortest)
    if low > LAP_MAX:
        raise _Redraw(f"a block of cells {CELL_MIN:g} m or wider has a perimeter of "
                      f"{low:.0f} m, above {LAP_MAX:g} m")
    scale = rng.uniform(low, LAP_MAX) / perimeter
    return [(x * scale, y * scale) for x, y in unit]


def _boundary(cells: set[tuple[int, int]]) -> list[tuple[int, int]]:
    """Corners (grid-line indices, counter-clockwise) of a simply connected union of cells."""
    step = {}  # each boundary edge, cell interior on its left
    for i, j in cells:
        for (a, b), (c, d), neighbour in (((i, j), (i + 1, j), (i, j - 1)),
                                          ((i + 1, j), (i + 1, j + 1), (i + 1, j)),
                                          ((i + 1, j + 1), (i, j + 1), (i, j + 1)),
                                          ((i, j + 1), (i, j), (i - 1, j))):
            if neighbour not in cells:
                step[(a, b)] = (c, d)
    start = min(step)
    loop = [start]
    while (nxt := step[loop[-1]]) != start:
        loop.append(nxt)
    if len(loop) != len(step):
        raise ValueError(f"cells {sorted(cells)} do not have one boundary")
    # keep only the corners: the points where the direction changes
    return [p for k, p in enumerate(loop)
            if _direction(loop[k - 1], p) != _direction(p, loop[(k + 1) % len(loop)])]


def _direction(a: tuple[int, int], b: tuple[int, int]) -> tuple[int, int]:
    return (b[0] - a[0], b[1] - a[1])


def _features(corners: list[tuple[float, float]], rng: np.random.Generator
              ) -> tuple[list[tuple[float, float]], int, int]:
    """Chicanes and S-bends inserted on the long sides of ``corners``, and their counts.

    An S-bend on side k moves the side's end sideways: the next side (perpendicular to it)
    takes up the step. The last side gets no S-bend, as its end is the first corner.
    """
    corners = list(corners)
    out: list[tuple[float, float]] = []
    n_chicanes = n_s_bends = 0
    n = len(corners)
    for k in range(n):
        (ax, ay), (bx, by) = corners[k], corners[(k + 1) % n]
        out.append((ax, ay))
        side = _distance((ax, ay), (bx, by))
        ux, uy = (bx - ax) / side, (by - ay) / side
        chicane = side >= FEATURE_MIN_SIDE and rng.random() < FEATURE_PROBABILITY
        s_bend = (k < n - 1 and side >= FEATURE_MIN_SIDE and not chicane
                  and rng.random() < FEATURE_PROBABILITY)
        if not (chicane or s_bend):
            continue
        offset = rng.uniform(*OFFSET_RANGE) * (1.0 if rng.random() < 0.5 else -1.0)
        ramp = rng.uniform(*RAMP_RANGE)
        plateau = rng.uniform(*PLATEAU_RANGE) if chicane else 0.0
        span = 2.0 * ramp + plateau if chicane else ramp
        room = side - 2.0 * FEATURE_END_GAP - span
        if room <= 0.0:
            continue
        a = FEATURE_END_GAP + rng.uniform(0.0, room)
        nx, ny = -uy * offset, ux * offset  # the step, to the left for offset > 0
        at = [(a, 0.0), (a + ramp, 1.0)]
        if chicane:
            at += [(a + ramp + plateau, 1.0), (a + span, 0.0)]
            n_chicanes += 1
        else:
            corners[k + 1] = (bx + nx, by + ny)
            n_s_bends += 1
        out.extend((ax + d * ux + f * nx, ay + d * uy + f * ny) for d, f in at)
    return out, n_chicanes, n_s_bends


def _fillet(corners: list[tuple[float, float]], rng: np.random.Generator) -> list[Piece]:
    """Lines and arcs: each corner rounded with a drawn radius, from the first side's start."""
    n = len(corners)
    sides = [(corners[k], corners[(k + 1) % n]) for k in range(n)]
    lengths = [_distance(a, b) for a, b in sides]
    units = [((b[0] - a[0]) / d, (b[1] - a[1]) / d) for (a, b), d in zip(sides, lengths,
                                                                          strict=True)]
    turns, cuts, radii = [], [], []
    for k in range(n):  # corner k joins side k - 1 to side k
        (ux, uy), (vx, vy) = units[k - 1], units[k]
        cross, dot = ux * vy - uy * vx, ux * vx + uy * vy
        half_tan = abs(cross) / (1.0 + dot)  # tan(|turn| / 2)
        turn = math.copysign(2.0 * atan(half_tan), cross)
        room = 0.5 * (min(lengths[k - 1], lengths[k]) - MIN_STRAIGHT)
        radius = min(rng.uniform(RADIUS_MIN, RADIUS_MAX), room / half_tan)
        if radius < RADIUS_MIN:
            raise _Redraw(f"corner at ({corners[k][0]:.1f}, {corners[k][1]:.1f}) m leaves "
                          f"room for a radius of {radius:.2f} m only")
        turns.append(turn)
        radii.append(radius)
        cuts.append(radius * half_tan)
    pieces = []
    for k in range(n):
        (ax, ay), _ = sides[k]
        c, s = units[k]
        start = cuts[k]
        pieces.append(Piece(ax + start * c, ay + start * s, c, s,
                            lengths[k] - cuts[k] - cuts[(k + 1) % n], 0.0))
        j = (k + 1) % n
        end = lengths[k] - cuts[j]
        pieces.append(Piece(ax + end * c, ay + end * s, c, s, radii[j] * abs(turns[j]),
                            math.copysign(1.0 / radii[j], turns[j])))
    return pieces


def _distance(a: tuple[float, float] | np.ndarray, b: tuple[float, float] | np.ndarray
              ) -> float:
    """Distance between two points [m], in basic arithmetic and sqrt (the same bits anywhere)."""
    dx, dy = float(b[0] - a[0]), float(b[1] - a[1])
    return math.sqrt(dx * dx + dy * dy)


def _start_on_longest_straight(pieces: list[Piece]) -> list[Piece]:
    """The pieces from the middle of the longest straight (split in two halves)."""
    k = max((i for i, p in enumerate(pieces) if p.curvature == 0.0),
            key=lambda i: pieces[i].length)
    line = pieces[k]
    half = 0.5 * line.length
    x, y, _, _ = line.at(half)
    return ([line._replace(x=x, y=y, length=line.length - half)] + pieces[k + 1:]
            + pieces[:k] + [line._replace(length=half)])


def _sample(pieces: list[Piece], spacing: float, arc_spacing: float
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Points of the centreline from s = 0 to before the closing point.

    Every piece's start, and points at most ``spacing`` [m] (``arc_spacing`` on an arc)
    apart inside it: abscissae (N,) [m], points (N, 2) [m], unit tangents (N, 2) [-] and
    the index (N,) of each point's piece.
    """
    s_out, xy_out, tangent_out, piece_out = [], [], [], []
    s0 = 0.0
    for k, p in enumerate(pieces):
        m = max(1, math.ceil(p.length / (spacing if p.curvature == 0.0 else arc_spacing)))
        for i in range(m):
            sigma = p.length * i / m
            x, y, tx, ty = p.at(sigma)
            s_out.append(s0 + sigma)
            xy_out.append((x, y))
            tangent_out.append((tx, ty))
            piece_out.append(k)
        s0 += p.length
    return np.array(s_out), np.array(xy_out), np.array(tangent_out), np.array(piece_out)


def _deviation(track: Track, pieces: list[Piece], piece_of_knot: np.ndarray) -> float:
    """Largest distance of the spline to the analytic centreline [m].

    Each segment (which spans one piece) at 16 interior points, against its piece's line or
    circle.
    """
    t = np.arange(1, 17) / 17.0
    s_knots = track.s_knots
    s = (s_knots[:-1, None] + t * np.diff(s_knots)[:, None]).ravel()
    xy = track.position(s)
    worst = 0.0
    for (x, y), k in zip(xy.tolist(), np.repeat(piece_of_knot, len(t)).tolist(), strict=True):
        p = pieces[k]
        if p.curvature == 0.0:
            d = abs((x - p.x) * p.uy - (y - p.y) * p.ux)
        else:
            r = 1.0 / p.curvature
            d = abs(_distance((x, y), (p.x - r * p.uy, p.y + r * p.ux)) - abs(r))
        worst = max(worst, d)
    return worst


def _check_clearance(s: np.ndarray, samples: np.ndarray, length: float) -> None:
    """Redraw if two parts of the road that are not neighbours along it come too close.

    Args:
        s: (N,) abscissae of the points [m].
        samples: (N, 2) centreline points [m].
        length: lap length [m].
    """
    for i, j in cKDTree(samples).query_pairs(MIN_CLEARANCE):
        apart = abs(s[i] - s[j])
        if min(apart, length - apart) > CLEARANCE_ARC:
            raise _Redraw(f"the road comes within {_distance(samples[i], samples[j]):.1f} m "
                          f"of itself at s = {s[i]:.0f} and {s[j]:.0f} m (least "
                          f"{MIN_CLEARANCE:g} m)")


def _track(name: str, pieces: list[Piece], rng: np.random.Generator
           ) -> tuple[Track, np.ndarray]:
    """The CHS with knots on the analytic centreline and the drawn road widths.

    Also returns the piece (K,) each segment spans.
    """
    s, xy, tangents, piece_of_knot = _sample(pieces, KNOT_SPACING, ARC_KNOT_SPACING)
    length = math.fsum(p.length for p in pieces)
    s = np.append(s, length)
    xy = np.vstack((xy, xy[:1]))
    tangents = np.vstack((tangents, tangents[:1]))
    if rng.random() < 0.5:
        width = float(rng.uniform(*WIDTH_RANGE))
        return Track(name, s, xy, tangents, road_width=width,
                     bound_low=-(0.5 * width - DEFAULT_MARGIN),
                     bound_high=0.5 * width - DEFAULT_MARGIN), piece_of_knot
    n_nodes = max(2, round(length / rng.uniform(*WIDTH_NODE_SPACING)))
    spacing = length / n_nodes
    sides = []
    for _ in range(2):
        w = rng.uniform(*SIDE_WIDTH_RANGE, n_nodes).tolist()
        w.append(w[0])
        at_knots = []
        for s_knot in s.tolist():  # linear between the nodes, in plain arithmetic
            i = min(int(s_knot / spacing), n_nodes - 1)
            f = (s_knot - i * spacing) / spacing
            at_knots.append(w[i] + f * (w[i + 1] - w[i]))
        sides.append(np.array(at_knots))
    road_width = math.fsum((sides[0][:-1] + sides[1][:-1]).tolist()) / (len(s) - 1)
    half = 0.5 * road_width - DEFAULT_MARGIN
    return Track(name, s, xy, tangents, road_width=road_width, bound_low=-half,
                 bound_high=half, width_left=sides[0], width_right=sides[1]), piece_of_knot
