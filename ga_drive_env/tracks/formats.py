"""Centreline files: the CSVs of the field and GPX tracks (docs/design.md §2.2).

One registry, :data:`FORMATS`: a file format is a :class:`TrackFormat` (its name, suffixes
and reader), and a CSV's way of giving points is a :class:`PointColumns` in
:data:`POINT_COLUMNS`; the accepted suffixes and the error texts are derived from them, so
a new format or a new kind of point columns is one entry.

CSV (comma or semicolon separated, UTF-8 with or without a byte-order mark; lines starting
with ``#`` are comments, except that a last comment line just before the data that names
as many columns as the data has is the header, as in the TUM racetrack database and the
F1TENTH racetracks, ``# x_m,y_m,w_tr_right_m,w_tr_left_m``). A file whose first data row
is all numbers with no such header has no header: its two columns are ``x,y`` [m], as
``np.savetxt(path, xy, delimiter=",")`` writes them (latitudes and longitudes, widths and
knots need a header). Columns, with the names recognised for each:

| kind          | columns                                                                   |
|---------------|---------------------------------------------------------------------------|
| points [m]    | ``x``/``x_m``, ``y``/``y_m``                                              |
| points [deg]  | ``lat``/``latitude``, ``lon``/``lng``/``longitude``                       |
| widths [m]    | ``w_right``/``w_tr_right_m``, ``w_left``/``w_tr_left_m`` (centreline to   |
|               | edge), or ``width``/``width_m`` (whole road, centred)                     |
| knots         | ``s,x,y,tx,ty`` [+ ``w_left,w_right``], written by ``Track.write_knots_csv`` |

Other columns (a raceline's ``s_m``, ``psi_rad``, ``vx_mps``...) are ignored. GPX: the
points of every track segment (else of every route, else the waypoints), through gpxpy
(the optional extra ``ga-drive[tracks]``); elevation is ignored.

Latitude and longitude are projected onto the local tangent plane of the WGS84 ellipsoid
at the points' centroid (east = x, north = y, :func:`local_tangent_plane`): exact at the
centroid, distances short by ``(d / R)^2 / 2`` at ``d`` from it (1.2 mm per km at 10 km),
with no seam at the 180th meridian or near the poles.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np

WGS84_A = 6_378_137.0
"""WGS84 semi-major axis [m]."""
WGS84_F = 1.0 / 298.257223563
"""WGS84 flattening [-]."""
ALIASES = {
    "x_m": "x", "y_m": "y", "latitude": "lat", "lat_deg": "lat", "lng": "lon", "long": "lon",
    "longitude": "lon", "lon_deg": "lon", "w_tr_right_m": "w_right", "w_right_m": "w_right",
    "width_right": "w_right", "w_tr_left_m": "w_left", "w_left_m": "w_left",
    "width_left": "w_left", "width_m": "width", "s_m": "s",
}
"""Column names of the field, mapped to ours."""


class Centreline(NamedTuple):
    """What a centreline file holds (:func:`read_centreline`)."""

    xy: np.ndarray
    """(N, 2) points in driving order [m] (for knots: the knot positions)."""
    width_left: np.ndarray | None
    """(N,) distance from each point to the left road edge [m], if the file has it."""
    width_right: np.ndarray | None
    """(N,) distance to the right edge [m]."""
    knots: dict[str, np.ndarray] | None
    """Columns ``s, x, y, tx, ty`` (and ``w_left, w_right``) of a knots file, else None."""
    meta: dict[str, str]
    """``key=value`` words of the comment lines."""


def read_centreline(path: str | os.PathLike, fmt: TrackFormat | None = None) -> Centreline:
    """Read a centreline file (see the module docstring) in ``fmt``, else by its suffix.

    Raises:
        ValueError: naming the file and what is wrong with it (and the line, if one is), or
            that its suffix is none of :func:`suffixes`.
    """
    path = Path(path)
    try:
        return (fmt or format_of(path)).read(path)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
    except OSError as exc:
        raise ValueError(f"{path}: cannot be read ({exc.strerror or exc})") from None


def format_of(path: str | os.PathLike) -> TrackFormat:
    """The registered format of ``path``'s suffix (ValueError naming the accepted ones)."""
    suffix = Path(path).suffix.lower()
    for fmt in FORMATS:
        if suffix in fmt.suffixes:
            return fmt
    raise ValueError(f"a centreline file must be {suffixes_text()}, got suffix {suffix!r}")


def suffixes() -> tuple[str, ...]:
    """Every suffix a centreline file may have, from :data:`FORMATS`."""
    return tuple(x for fmt in FORMATS for x in fmt.suffixes)


def suffixes_text() -> str:
    """The accepted suffixes for error texts: ``.csv or .gpx``."""
    *first, last = suffixes()
    return f"{', '.join(first)} or {last}" if first else last


def local_tangent_plane(lat_deg: np.ndarray, lon_deg: np.ndarray,
                        origin_deg: tuple[float, float] | None = None) -> np.ndarray:
    """East and north (N, 2) [m] of geodetic points on the WGS84 tangent plane at their centroid.

    Geodetic -> Earth-centred (ECEF) on the ellipsoid -> east-north-up about the point of
    the ellipsoid below the points' ECEF centroid, or about ``origin_deg`` (lat, lon) if
    given; the up component is dropped.
    """
    lat, lon = np.radians(lat_deg), np.radians(lon_deg)
    if not ((np.abs(lat_deg) <= 90.0).all() and (np.abs(lon_deg) <= 360.0).all()):
        raise ValueError("latitudes must be in [-90, 90] and longitudes in [-360, 360] degrees")
    ecef = _ecef(lat, lon)
    if origin_deg is None:
        cx, cy, cz = ecef.mean(axis=0)
        e2 = WGS84_F * (2.0 - WGS84_F)
        lon0 = math.atan2(cy, cx)
        lat0 = math.atan2(cz, (1.0 - e2) * math.hypot(cx, cy))
    else:
        lat0, lon0 = math.radians(origin_deg[0]), math.radians(origin_deg[1])
    origin = _ecef(np.array([lat0]), np.array([lon0]))[0]
    d = ecef - origin
    east = -math.sin(lon0) * d[:, 0] + math.cos(lon0) * d[:, 1]
    north = (-math.sin(lat0) * math.cos(lon0) * d[:, 0] - math.sin(lat0) * math.sin(lon0) * d[:, 1]
             + math.cos(lat0) * d[:, 2])
    return np.column_stack((east, north))


def _ecef(lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
    e2 = WGS84_F * (2.0 - WGS84_F)
    n = WGS84_A / np.sqrt(1.0 - e2 * np.sin(lat) ** 2)
    return np.column_stack((n * np.cos(lat) * np.cos(lon), n * np.cos(lat) * np.sin(lon),
                            n * (1.0 - e2) * np.sin(lat)))


def _read_text(path: Path) -> str:
    data = path.read_bytes()
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ValueError(f"not UTF-8 text (byte 0x{data[exc.start]:02x} at offset "
                         f"{exc.start}); save it as UTF-8") from None


def _is_number(field: str) -> bool:
    try:
        float(field)
    except ValueError:
        return False
    return True


def _header_of(fields: list[str], last_comment: str, delimiter: str, lineno: int
               ) -> list[str]:
    """The header of a CSV whose first non-comment line (number ``lineno``) is ``fields``.

    ``fields`` itself when they are names; else the last comment line before them when it
    names as many columns; else :data:`HEADERLESS_COLUMNS` (ValueError unless there are as
    many fields).
    """
    if not all(_is_number(f) for f in fields):
        return fields
    named = [f.strip() for f in last_comment.split(delimiter)]
    if len(named) == len(fields) and not any(_is_number(f) for f in named):
        return named
    if len(fields) != len(HEADERLESS_COLUMNS):
        raise ValueError(f"line {lineno}: a CSV without a header line must have "
                         f"{len(HEADERLESS_COLUMNS)} columns, {','.join(HEADERLESS_COLUMNS)} [m]; "
                         f"got {len(fields)}: name the columns in a header line (x,y or "
                         "lat,lon, and the width columns)")
    return list(HEADERLESS_COLUMNS)


def _read_csv(path: Path) -> tuple[dict[str, np.ndarray], list[str]]:
    """Columns by (normalised) name and the comment lines."""
    text = _read_text(path)
    lines = [(k, line) for k, line in enumerate(text.splitlines(), start=1) if line.strip()]
    if not lines:
        raise ValueError("the file is empty")
    first_data = next((line for _, line in lines if not line.lstrip().startswith("#")), "")
    delimiter = ";" if ";" in first_data and "," not in first_data else ","
    comments: list[tuple[int, str]] = []
    header: list[str] | None = None
    rows: list[tuple[int, list[str]]] = []
    for lineno, line in lines:
        stripped = line.lstrip()
        if stripped.startswith("#"):
            if header is None and not rows:
                comments.append((lineno, stripped[1:].strip()))
            continue
        fields = [f.strip() for f in next(csv.reader(io.StringIO(line), delimiter=delimiter))]
        if header is None:
            header = _header_of(fields, comments[-1][1] if comments else "", delimiter, lineno)
            if header is fields:
                continue
        if len(fields) != len(header):
            raise ValueError(f"line {lineno}: {len(fields)} fields, header has {len(header)}")
        rows.append((lineno, fields))
    if header is None:
        raise ValueError("no header line (x,y or lat,lon)")
    if not rows:
        raise ValueError(f"a header ({','.join(header)}) but no data rows")
    names = [ALIASES.get(h.lower(), h.lower()) for h in header]
    try:
        data = np.array([r for _, r in rows], dtype=float)
    except ValueError:
        bad = next(k for k, r in rows if not all(_is_number(f) for f in r))
        raise ValueError(f"line {bad}: non-numeric value") from None
    finite = np.isfinite(data).all(axis=1)
    if not finite.all():
        raise ValueError(f"line {rows[int(np.argmin(finite))][0]}: non-finite value")
    return {name: data[:, i] for i, name in enumerate(names)}, [c for _, c in comments]


def _read_csv_centreline(path: Path) -> Centreline:
    cols, comments = _read_csv(path)
    meta = dict(c.split("=", 1) for c in " ".join(comments).split() if "=" in c)
    if set(KNOT_COLUMNS) <= cols.keys():
        return Centreline(np.column_stack((cols["x"], cols["y"])), cols.get("w_left"),
                          cols.get("w_right"), cols, meta)
    points = next((p for p in POINT_COLUMNS if set(p.columns) <= cols.keys()), None)
    if points is None:
        needs = " or ".join(f"{','.join(p.columns)} [{p.unit}]" for p in POINT_COLUMNS)
        raise ValueError(f"needs columns {needs} (or x_m,y_m), got {sorted(cols)}")
    xy = points.to_xy(*(cols[c] for c in points.columns))
    left, right = cols.get("w_left"), cols.get("w_right")
    if "width" in cols and left is None and right is None:
        left = right = 0.5 * cols["width"]
    if (left is None) != (right is None):
        raise ValueError("has one of the width columns w_left, w_right but not the other")
    return Centreline(xy, left, right, None, meta)


def _read_gpx(path: Path) -> Centreline:
    try:
        import gpxpy
        import gpxpy.gpx
    except ImportError:
        raise ValueError("reading GPX needs gpxpy: pip install 'ga-drive[tracks]'") from None
    try:
        gpx = gpxpy.parse(_read_text(path))
    except gpxpy.gpx.GPXException as exc:
        raise ValueError(f"not a readable GPX file ({exc})") from None
    points = [p for t in gpx.tracks for seg in t.segments for p in seg.points]
    if not points:
        points = [p for r in gpx.routes for p in r.points] or list(gpx.waypoints)
    if not points:
        raise ValueError("no track, route or waypoint in the GPX file")
    lat = np.array([p.latitude for p in points], dtype=float)
    lon = np.array([p.longitude for p in points], dtype=float)
    return Centreline(local_tangent_plane(lat, lon), None, None, None, {})


class PointColumns(NamedTuple):
    """A way a CSV gives its points: the columns (after :data:`ALIASES`) and their conversion."""

    columns: tuple[str, str]
    unit: str
    """Unit of the columns, for error texts."""
    to_xy: Callable[[np.ndarray, np.ndarray], np.ndarray]
    """The two columns -> (N, 2) points [m]."""


POINT_COLUMNS = (
    PointColumns(("x", "y"), "m", lambda x, y: np.column_stack((x, y))),
    PointColumns(("lat", "lon"), "deg", local_tangent_plane),
)
"""Point columns a CSV may have, in order of preference."""
HEADERLESS_COLUMNS = ("x", "y")
"""The columns of a CSV whose first data row comes with no header (``np.savetxt``'s) [m]."""
KNOT_COLUMNS = ("s", "x", "y", "tx", "ty")
"""Columns of a knots file (``Track.write_knots_csv``), read back with no refit."""


class TrackFormat(NamedTuple):
    """A centreline file format: its name, the suffixes it is recognised by and its reader."""

    name: str
    suffixes: tuple[str, ...]
    """Lower-case, with the dot."""
    read: Callable[[Path], Centreline]
    """Reads a file; ValueError saying what is wrong (the caller adds the file's name)."""


CSV = TrackFormat("CSV", (".csv",), _read_csv_centreline)
GPX = TrackFormat("GPX", (".gpx",), _read_gpx)
FORMATS: tuple[TrackFormat, ...] = (CSV, GPX)
"""Every centreline file format read; :func:`read_centreline` picks one by suffix."""
