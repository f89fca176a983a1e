"""City blocks from an OpenStreetMap extract: the closed road around a block (docs/design.md §2.7).

:func:`block_track` reads the drivable streets of an extract (``.osm.pbf`` or ``.osm`` XML,
with pyosmium, the extra ``ga-drive[osm]``), projects them on the WGS84 local tangent plane
at the given point (:func:`ga_drive_env.tracks.formats.local_tangent_plane`), nodes them
where they cross and cuts the plane into blocks (shapely's polygonize: dead ends and
streets that bound no block drop out). The block containing the point, or else the nearest
one within :data:`MAX_BLOCK_DISTANCE`, gives the road: its boundary (the streets'
centrelines) counter-clockwise from the middle of its longest segment, every
:data:`SPACING`, with each point's width from the street it lies on (:func:`street_width`),
fitted by :meth:`Track.from_points` with its corners rounded (:mod:`.corners`) and gated.
One-way tags are ignored: the block is driven counter-clockwise.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ga_drive_env.tracks.formats import WGS84_A, WGS84_F, local_tangent_plane
from ga_drive_env.tracks.quality import QualityGate
from ga_drive_env.tracks.track import Track

PREFIX = "osm:"
""":func:`ga_drive_env.tracks.track.load_track` specs: ``osm:PATH@LAT,LON``."""
STREET_WIDTHS = {
    "motorway": 14.0, "trunk": 12.0, "primary": 10.0, "secondary": 9.0, "tertiary": 8.0,
    "unclassified": 6.5, "residential": 6.0, "living_street": 5.5, "motorway_link": 6.0,
    "trunk_link": 6.0, "primary_link": 6.0, "secondary_link": 6.0, "tertiary_link": 6.0,
}
"""Drivable ``highway`` classes and the full road width each has without a ``width`` or
``lanes`` tag [m] (service roads, tracks and paths are not streets here)."""
LANE_WIDTH = 3.0
"""Width of a lane, for a way tagged ``lanes`` but not ``width`` [m]."""
MIN_WIDTH = 4.0
"""Narrowest road taken from a tag; narrower tags are raised to it (the planners keep 1 m
margins to either edge) [m]."""
MIN_RADIUS = 8.0
"""Default radius the corners at intersections are rounded to, raised to 1.5 times the
block's widest half road if that is more [m]. A block whose corners it cannot round (two
corners closer than their fillets) or that then fails the gate is tried again with the
radius times :data:`RADIUS_STEP`, down to :data:`RADIUS_FLOOR` half roads."""
RADIUS_STEP = 0.85
"""Factor between two radii tried [-]."""
RADIUS_FLOOR = 1.2
"""Smallest radius tried, in widest half roads (a 4 m CHS overshoots a fillet by up to
12 %, and the gate wants every radius above the half road) [-]."""
MAX_BLOCK_DISTANCE = 100.0
"""A point outside every block takes the nearest one up to this far away [m]."""
SPACING = 0.5
"""Spacing of the points along the block's boundary that are fitted [m]."""
DATA_DIR = Path(__file__).resolve().parent.parent / "data" / "osm"
"""The shipped extracts: ``helsinki.osm`` (scripts/cut_osm_extract.py; ODbL, see
``ATTRIBUTION.md`` there)."""
INSTALL_HINT = "reading OpenStreetMap extracts needs pyosmium: pip install 'ga-drive[osm]'"


class Way(NamedTuple):
    """A drivable way of an extract."""

    way_id: int
    node_ids: tuple[int, ...]
    lat_lon: tuple[tuple[float, float], ...]
    """(lat, lon) of each node [deg]."""
    tags: dict[str, str]


def read_ways(path: str | os.PathLike) -> list[Way]:
    """The drivable ways (``highway`` in :data:`STREET_WIDTHS`) of an extract, by id.

    Raises:
        ModuleNotFoundError: pyosmium is not installed (with the install hint).
        ValueError: the file is missing or not an extract.
    """
    try:
        import osmium
    except ImportError:
        raise ModuleNotFoundError(INSTALL_HINT) from None
    if not Path(path).is_file():
        raise ValueError(f"{path}: no such OSM extract (nor in {DATA_DIR})")
    ways = []
    try:
        processor = osmium.FileProcessor(str(path)).with_locations().with_filter(
            osmium.filter.EntityFilter(osmium.osm.WAY))
        for way in processor:
            tags = dict(way.tags)
            if tags.get("highway") not in STREET_WIDTHS or tags.get("area") == "yes":
                continue
            nodes = [n for n in way.nodes if n.location.valid()]
            if len(nodes) >= 2:
                ways.append(Way(way.id, tuple(n.ref for n in nodes),
                                tuple((n.location.lat, n.location.lon) for n in nodes), tags))
    except RuntimeError as exc:
        raise ValueError(f"{path}: not a readable OSM extract ({exc})") from None
    return sorted(ways, key=lambda w: w.way_id)


def street_width(tags: dict[str, str]) -> float:
    """Full road width of a way [m] from its tags.

    Its ``width`` tag, else ``lanes * LANE_WIDTH``, else its class's default
    (:data:`STREET_WIDTHS`); at least :data:`MIN_WIDTH`.
    """
    width = _number(tags.get("width", "").removesuffix("m").strip())
    if width is None and (lanes := _number(tags.get("lanes", ""))) is not None:
        width = lanes * LANE_WIDTH
    if width is None:
        width = STREET_WIDTHS[tags["highway"]]
    return max(width, MIN_WIDTH)


def _number(text: str) -> float | None:
    value = _float(text)
    return value if value is not None and value > 0.0 else None


class Block(NamedTuple):
    """The road around a city block, before the fit."""

    xy: np.ndarray
    """(N, 2) boundary points every :data:`SPACING`, counter-clockwise, on the tangent plane
    at the point asked for [m]."""
    widths: np.ndarray
    """(N,) full road width at each point, from the street it lies on [m]."""
    distance: float
    """Distance from the point to the block, 0 inside it [m]."""


def find_block(path: str | os.PathLike, lat: float, lon: float) -> Block:
    """The block of ``path``'s streets that contains (lat, lon), or the nearest one.

    Raises:
        ValueError: an extract without drivable streets, streets that bound no block, a
            point farther than :data:`MAX_BLOCK_DISTANCE` from every block.
    """
    import shapely
    from shapely.geometry import Point
    from shapely.geometry.polygon import orient

    ways, lines, faces = _faces(path, lat, lon)
    here = Point(0.0, 0.0)
    distances = np.array([face.distance(here) for face in faces])
    k = int(np.argmin(distances))
    if distances[k] > MAX_BLOCK_DISTANCE:
        raise ValueError(
            f"the point {lat}, {lon} is in no block of {path}: the nearest is "
            f"{distances[k]:.0f} m away, more than {MAX_BLOCK_DISTANCE:g} m")
    ring = np.array(orient(faces[k], 1.0).exterior.coords)[:-1]
    xy = _resample_from_longest_side(ring)
    tree = shapely.STRtree(lines)
    nearest = tree.query_nearest(shapely.points(xy), all_matches=False)[1]
    widths = np.array([street_width(ways[i].tags) for i in nearest])
    return Block(xy, widths, float(distances[k]))


def _faces(path: str | os.PathLike, lat: float, lon: float) -> tuple[list[Way], list, list]:
    """The drivable ways, their lines and the blocks they bound, on the plane at (lat, lon)."""
    import shapely
    from shapely.geometry import LineString

    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        raise ValueError(f"the point must be lat in [-90, 90], lon in [-180, 180] degrees, got "
                         f"{lat!r}, {lon!r}")
    ways = read_ways(path)
    if not ways:
        raise ValueError(f"{path}: the extract has no drivable streets (highway = "
                         f"{', '.join(STREET_WIDTHS)})")
    lines = [LineString(local_tangent_plane(*np.array(way.lat_lon).T, (lat, lon)))
             for way in ways]
    faces = list(shapely.polygonize(shapely.get_parts(shapely.unary_union(lines))).geoms)
    if not faces:
        raise ValueError(f"{path}: its {len(ways)} drivable streets bound no block")
    return ways, lines, faces


class BlockInfo(NamedTuple):
    """A block of :func:`list_blocks`."""

    lat: float
    """Latitude of a point well inside it [deg]."""
    lon: float
    """Its longitude [deg]."""
    perimeter: float
    """Length of its boundary, before its corners are rounded [m]."""
    area: float
    """[m^2]."""


def list_blocks(path: str | os.PathLike, bbox: tuple[float, float, float, float]
                ) -> list[BlockInfo]:
    """The blocks whose inner point lies in ``bbox`` (south, west, north, east [deg]).

    Listed north to south, then west to east; each point picks its block for
    :func:`block_track`. The point is shapely's representative point, taken back to
    latitude and longitude by the plane's radii of curvature at the box's centre (a
    centimetre off at 300 m: well inside a block).
    """
    south, west, north, east = bbox
    if not (south < north and west < east):
        raise ValueError(f"the box must be SOUTH,WEST,NORTH,EAST with south < north and west < "
                         f"east [deg], got {bbox}")
    lat0, lon0 = 0.5 * (south + north), 0.5 * (west + east)
    _, _, faces = _faces(path, lat0, lon0)
    e2 = WGS84_F * (2.0 - WGS84_F)
    sin0 = math.sin(math.radians(lat0))
    prime = WGS84_A / math.sqrt(1.0 - e2 * sin0**2)  # radius of curvature east-west
    meridian = prime * (1.0 - e2) / (1.0 - e2 * sin0**2)  # and north-south
    blocks = []
    for face in faces:
        inner = face.representative_point()
        lat = lat0 + math.degrees(inner.y / meridian)
        lon = lon0 + math.degrees(inner.x / (prime * math.cos(math.radians(lat0))))
        if south <= lat <= north and west <= lon <= east:
            blocks.append(BlockInfo(round(lat, 6), round(lon, 6), face.exterior.length,
                                    face.area))
    return sorted(blocks, key=lambda b: (-b.lat, b.lon))


def _resample_from_longest_side(ring: np.ndarray) -> np.ndarray:
    """Points every :data:`SPACING` (or a little less) round a ring (N, 2).

    They start in the middle of its longest side.
    """
    longest = int(np.argmax(np.hypot(*(np.roll(ring, -1, axis=0) - ring).T)))
    ring = np.roll(ring, -longest, axis=0)
    closed = np.vstack((ring, ring[:1]))
    arc = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(closed, axis=0).T))))
    n = int(math.ceil(arc[-1] / SPACING))
    s = (0.5 * arc[1] + np.arange(n) * (arc[-1] / n)) % arc[-1]
    return np.column_stack((np.interp(s, arc, closed[:, 0]), np.interp(s, arc, closed[:, 1])))


def block_track(path: str | os.PathLike, lat: float, lon: float,
                min_radius: float | None = None, **kw: object) -> Track:
    """The fitted road around the block of ``path`` at (lat, lon) (see the module docstring).

    Args:
        path: the extract (``.osm.pbf`` or ``.osm``), or the name of one in :data:`DATA_DIR`.
        lat: latitude of the point [deg].
        lon: longitude [deg].
        min_radius: corner radius [m]; default the largest of :data:`MIN_RADIUS` (or 1.5
            widest half roads) and its reductions that passes.
        **kw: passed to :meth:`Track.from_points` (``ds``, ``gate``, ...); the default gate
            lifts only the residual check (``max_residual=inf``).

    Raises:
        ValueError: as :func:`find_block`, or a block that fails the quality gate (which
            rule, and where).
    """
    path = resolve(path)
    block = find_block(path, lat, lon)
    half = 0.5 * block.widths
    kw.setdefault("name", f"{PREFIX}{Path(path).name}@{lat},{lon}")
    # the points are a ring, in order by construction, and the fillets move them on purpose
    kw.setdefault("gate", QualityGate(max_residual=math.inf))
    if min_radius is None:  # the largest radius that rounds the block's corners
        radius = max(MIN_RADIUS, 1.5 * float(half.max()))
        radii = []
        while radius >= RADIUS_FLOOR * float(half.max()) and len(radii) < 8:
            radii.append(round(radius, 2))
            radius *= RADIUS_STEP
    else:
        radii = [min_radius]
    for radius in radii:
        try:
            return Track.from_points(block.xy, width_left=half, width_right=half,
                                     min_radius=radius, **kw)
        except ValueError as exc:
            failure = exc
    tried = ", ".join(f"{r:g}" for r in radii)
    raise ValueError(f"the block at {lat}, {lon} of {path} fails with min_radius = {tried} m: "
                     f"{failure}") from None


def resolve(path: str | os.PathLike) -> Path:
    """``path``, or the shipped extract of that name if there is no such file here."""
    return Path(path) if Path(path).is_file() or not (DATA_DIR / path).is_file() \
        else DATA_DIR / path


def parse_spec(spec: str) -> tuple[str, float, float] | None:
    """``(path, lat, lon)`` of an ``osm:PATH@LAT,LON`` spec; None for another spec.

    Raises:
        ValueError: an ``osm:`` spec without ``@LAT,LON`` numbers.
    """
    if not spec.startswith(PREFIX):
        return None
    path, at, point = spec.removeprefix(PREFIX).rpartition("@")
    parts = point.split(",")
    numbers = [_float(p) for p in parts] if len(parts) == 2 else []
    if not at or not path or len(numbers) != 2 or None in numbers:
        raise ValueError(f"track {spec!r}: an OSM block is 'osm:PATH@LAT,LON' (degrees), "
                         f"e.g. 'osm:helsinki.osm@60.1690,24.9410'")
    return path, numbers[0], numbers[1]


def _float(text: str) -> float | None:
    try:
        value = float(text)
    except ValueError:
        return None
    return value if math.isfinite(value) else None
