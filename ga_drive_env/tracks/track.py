"""Track: the centreline as a closed Cubic Hermite Spline (docs/design.md §2, paper §III-A).

Conventions: the lap is driven counter-clockwise for the shipped urban lap (a user's points
are driven in the order given); ``s`` is arc length from the first knot, wrapped modulo the
lap length L only by :func:`ga_drive_env.kernels.chs.wrap_s`; ``y`` is positive to the left;
``theta_c`` is the centreline heading (eq:CHS_2). Knot tangents are stored per metre
(dp/ds, about unit length), so the eq:CHS_1 tangent of segment j is ``h_j * tangents[j]``.

Fitting (:meth:`Track.from_points`, paper eq:res_1):

1. Raw points get abscissae u_k from a de-noised chord length (chords of at least ds/8).
2. ``K = round(L / ds)`` knots at equal u; each knot position is a local quadratic
   regression of the raw points within ``ds * 3/8`` of it (resampling the noisy survey;
   2 cm of noise left at a knot would show as 0.005 1/m of spurious curvature).
3. Tangents: linear least squares against all raw points, ``min sum ||f_CHS(u_k) - p_k||^2``.
4. Each segment's true arc length is measured (Gauss-Legendre) and u_k is replaced by the
   abscissa of each point's foot on the spline, re-scaled to those lengths (parameter
   correction: without it the fit trades shape for uniform speed, and a 5.3 m circle
   shows 2.6 % curvature ripple instead of 0.5 %). 2.-4. repeat until every segment's
   arc length matches its knot spacing to 1e-5; the knot abscissae are finally set to the
   spline's own cumulative arc length, so s is arc length at every knot and within a few
   millimetres inside a segment.

The fit's symmetric Hausdorff distance to the raw points is kept in ``Track.fit_hausdorff``.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ga_drive_env.kernels import chs
from ga_drive_env.kernels.chs import wrap_angle

DATA_DIR = Path(__file__).resolve().parent.parent / "data"
URBAN_LAP_KNOTS_CSV = DATA_DIR / "urban_lap_knots.csv"
"""Knots of the shipped urban lap (:meth:`Track.urban_lap`)."""
URBAN_LAP_SURVEY_CSV = DATA_DIR / "urban_lap_survey.csv"
"""The simulated survey they were fitted to (``tracks.urban_lap.synthesise_survey``)."""
EARTH_RADIUS = 6_371_008.8
"""Mean Earth radius used by the lat/lon projection [m]."""
MIN_POINTS = 10
"""Fewest centreline points :meth:`Track.from_points` accepts."""
FIT_ITERATIONS = 20
"""Most parameter-correction passes of the fit; they stop once no tangent moves 1e-5."""
_GAUSS = np.polynomial.legendre.leggauss(16)


class Turn(NamedTuple):
    """A curve of the lap, found where |kappa| exceeds a threshold (:meth:`Track.turns`)."""

    number: int
    """1-based, in driving order from s = 0."""
    s_start: float
    """Abscissa where |kappa| first exceeds the threshold [m]."""
    s_end: float
    """Abscissa where it drops below again [m] (smaller than s_start if it wraps)."""
    s_apex: float
    """Abscissa of the largest |kappa| [m]."""
    min_radius: float
    """Smallest radius of curvature, 1 / max |kappa| [m]."""
    direction: int
    """+1 for a left turn, -1 for a right turn."""


def _closed_array(name: str, value: object, ncol: int, n: int | None) -> np.ndarray:
    arr = np.array(value, dtype=float)
    shape = (n,) if ncol == 0 else (n, ncol)
    if arr.ndim != len(shape) or (ncol and arr.shape[1] != ncol) or arr.shape[0] < 5 or (
        n is not None and arr.shape[0] != n
    ):
        raise ValueError(f"Track.{name} must have shape {shape} with >= 5 rows (as many as "
                         f"s_knots), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"Track.{name} must be finite")
    return arr


def _check_road(road_width: float, bound_low: float, bound_high: float) -> None:
    if not (math.isfinite(road_width) and road_width > 0.0):
        raise ValueError(f"Track.road_width must be finite and > 0, got {road_width}")
    if not (math.isfinite(bound_low) and bound_low < 0.0):
        raise ValueError(f"Track.bound_low must be finite and < 0, got {bound_low}")
    if not (math.isfinite(bound_high) and bound_high > 0.0):
        raise ValueError(f"Track.bound_high must be finite and > 0, got {bound_high}")
    for name, b in (("bound_low", bound_low), ("bound_high", bound_high)):
        if abs(b) > 0.5 * road_width:
            raise ValueError(f"Track.{name} must satisfy |{name}| <= road_width / 2 = "
                             f"{0.5 * road_width}, got {b}")


@dataclass(frozen=True, eq=False, repr=False)
class Track:
    """Closed road centreline: a CHS of eq:CHS_1 with arc-length knot abscissae."""

    name: str
    """Label for logs and figures."""
    s_knots: np.ndarray
    """(K+1,) knot abscissae [m], increasing, ``s_knots[0] = 0``, ``s_knots[-1] = L``."""
    points: np.ndarray
    """(K+1, 2) knot positions X, Y [m]; closed, the last row equals the first."""
    tangents: np.ndarray
    """(K+1, 2) knot tangents dp/ds [-] (per metre); closed."""
    road_width: float = 5.5
    """Road width, centred on the centreline [m]."""
    bound_low: float = -1.75
    """Planner's lower lateral bound on the CoG, b_yl [m]."""
    bound_high: float = 1.75
    """Planner's upper lateral bound on the CoG, b_yh [m]."""
    fit_hausdorff: float = math.nan
    """Hausdorff distance of the fit to the points it was fitted to [m]; NaN if unknown."""
    _cache: dict = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str):
            raise ValueError(f"Track.name must be a str, got {self.name!r}")
        s = _closed_array("s_knots", self.s_knots, 0, None)
        pts = _closed_array("points", self.points, 2, s.shape[0])
        tng = _closed_array("tangents", self.tangents, 2, s.shape[0])
        if s[0] != 0.0 or not (np.diff(s) > 0.0).all():
            raise ValueError("Track.s_knots must start at 0 and be strictly increasing")
        scale = max(1.0, float(np.abs(pts).max()))
        if np.abs(pts[-1] - pts[0]).max() > 1e-9 * scale:
            raise ValueError("Track.points must be closed: the last row must equal the first")
        if np.abs(tng[-1] - tng[0]).max() > 1e-9 or (np.hypot(*tng.T) == 0.0).any():
            raise ValueError("Track.tangents must be closed and non-zero")
        _check_road(float(self.road_width), float(self.bound_low), float(self.bound_high))
        h = float(self.fit_hausdorff)
        if not (math.isnan(h) or h >= 0.0):
            raise ValueError(f"Track.fit_hausdorff must be NaN or >= 0, got {h}")
        pts[-1] = pts[0]
        tng[-1] = tng[0]
        for name, arr in (("s_knots", s), ("points", pts), ("tangents", tng)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        for arr in (self.s_knots, self.points, self.tangents):
            arr.setflags(write=False)

    def __repr__(self) -> str:
        return (f"Track(name={self.name!r}, length={self.length:.2f} m, "
                f"n_knots={self.n_knots}, road_width={self.road_width})")

    @property
    def length(self) -> float:
        """Lap length L [m]."""
        return float(self.s_knots[-1])

    @property
    def n_knots(self) -> int:
        """Number of distinct knots K (= number of segments)."""
        return self.s_knots.shape[0] - 1

    # --- geometry queries ----------------------------------------------------------------
    def _evaluate(self, s: np.ndarray | float) -> tuple[tuple[int, ...], np.ndarray]:
        s = np.asarray(s, dtype=float)
        if not np.isfinite(s).all():
            raise ValueError("s must be finite")
        out = np.empty((s.size, 6))
        chs.evaluate_chs(self.s_knots, self.points, self.tangents, s.ravel(), out)
        return s.shape, out

    def position(self, s: np.ndarray | float) -> np.ndarray:
        """Centreline point (X, Y) [m] at abscissa ``s`` [m], shape ``s.shape + (2,)``."""
        shape, out = self._evaluate(s)
        return out[:, :2].reshape(*shape, 2)

    def heading(self, s: np.ndarray | float) -> np.ndarray:
        """Centreline heading theta_c = atan2(Y'_s, X'_s) in (-pi, pi] [rad] (eq:CHS_2)."""
        shape, out = self._evaluate(s)
        return np.arctan2(out[:, 3], out[:, 2]).reshape(shape)

    def curvature(self, s: np.ndarray | float) -> np.ndarray:
        """Curvature theta'_cs [1/m], positive turning left (eq:CHS_2)."""
        shape, o = self._evaluate(s)
        kappa = (o[:, 2] * o[:, 5] - o[:, 3] * o[:, 4]) / np.hypot(o[:, 2], o[:, 3]) ** 3
        return kappa.reshape(shape)

    def to_global(self, s: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """World point [m] at abscissa ``s`` and lateral offset ``y`` (left positive) [m]."""
        s, y = np.broadcast_arrays(np.asarray(s, dtype=float), np.asarray(y, dtype=float))
        shape, o = self._evaluate(s)
        speed = np.hypot(o[:, 2], o[:, 3])
        yf = y.ravel()
        xy = np.column_stack((o[:, 0] - yf * o[:, 3] / speed, o[:, 1] + yf * o[:, 2] / speed))
        return xy.reshape(*shape, 2)

    def to_frenet(self, x: np.ndarray | float, y: np.ndarray | float
                  ) -> tuple[np.ndarray, np.ndarray]:
        """Closest-point projection: ``(s in [0, L), signed lateral offset)`` [m].

        Unique within the smallest radius of curvature of the centreline (see
        :func:`ga_drive_env.kernels.chs.project_to_frenet`).
        """
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        xy = np.column_stack((x.ravel(), y.ravel()))
        if not np.isfinite(xy).all():
            raise ValueError("x and y must be finite")
        out = np.empty_like(xy)
        chs.project_to_frenet(self.s_knots, self.points, self.tangents, xy, out)
        return out[:, 0].reshape(x.shape), out[:, 1].reshape(x.shape)

    def heading_error(self, s: np.ndarray | float, psi: np.ndarray | float) -> np.ndarray:
        """``psi - theta_c(s)`` wrapped to (-pi, pi] [rad]."""
        return wrap_angle(np.asarray(psi, dtype=float) - self.heading(s))

    def table(self, spacing: float = 0.05) -> chs.TrackTable:
        """Uniform heading/curvature table for the kernels, sampled from the exact spline.

        Args:
            spacing: largest table step [m]; the step used is ``L / (n - 1)``.

        Returns:
            A cached :class:`~ga_drive_env.kernels.chs.TrackTable` with read-only arrays,
            theta unwrapped so that ``theta[-1] = theta[0] + 2 pi * winding``.
        """
        if not (math.isfinite(spacing) and 0.0 < spacing <= self.length / 8.0):
            raise ValueError(f"spacing must be in (0, L/8], got {spacing}")
        key = ("table", float(spacing))
        if key not in self._cache:
            n = int(math.ceil(self.length / spacing)) + 1
            ds = self.length / (n - 1)
            s = np.arange(n - 1) * ds
            theta = np.unwrap(self.heading(s))
            end = theta[-1] + (self.heading(0.0) - theta[-1] + np.pi) % (2 * np.pi) - np.pi
            winding = round((end - theta[0]) / (2.0 * np.pi))
            theta = np.append(theta, theta[0] + 2.0 * np.pi * winding)
            kappa = self.curvature(s)
            kappa = np.append(kappa, kappa[0])
            theta.setflags(write=False)
            kappa.setflags(write=False)
            self._cache[key] = chs.TrackTable(self.length, ds, theta, kappa)
        return self._cache[key]

    def edges(self, spacing: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
        """Left and right road edges, each (M, 2) [m] and closed, every ``spacing`` [m]."""
        s = np.linspace(0.0, self.length, int(math.ceil(self.length / spacing)) + 1)
        half = 0.5 * self.road_width
        return self.to_global(s, half), self.to_global(s, -half)

    def turns(self, kappa_threshold: float = 0.025, merge_gap: float = 2.0,
              min_length: float = 1.0) -> tuple[Turn, ...]:
        """Curves of the lap in driving order: runs where |kappa| >= ``kappa_threshold``.

        Args:
            kappa_threshold: curvature marking a turn [1/m] (0.025: radii under 40 m).
            merge_gap: runs separated by less than this are one turn [m].
            min_length: shorter runs (the fit's ringing after a sharp turn) are dropped [m].
        """
        key = ("turns", float(kappa_threshold), float(merge_gap), float(min_length))
        if key in self._cache:
            return self._cache[key]
        tab = self.table()
        mask = np.abs(tab.kappa[:-1]) >= kappa_threshold
        result: list[Turn] = []
        if mask.any() and not mask.all():
            shift = int(np.argmin(mask))  # start the scan on a straight
            m = np.concatenate(([False], np.roll(mask, -shift), [False])).astype(np.int8)
            starts = np.flatnonzero(np.diff(m) == 1)
            ends = np.flatnonzero(np.diff(m) == -1)
            runs = [[starts[0], ends[0]]]
            for a, b in zip(starts[1:], ends[1:], strict=True):
                if (a - runs[-1][1]) * tab.ds < merge_gap:
                    runs[-1][1] = b
                else:
                    runs.append([a, b])
            for a, b in (r for r in runs if (r[1] - r[0]) * tab.ds >= min_length):
                s0 = (a + shift) * tab.ds
                span = (b - a) * tab.ds
                s_fine = s0 + np.arange(0.0, span, 0.01)
                inner = self.s_knots[:-1][(self.s_knots[:-1] - s0) % self.length < span]
                s_fine = np.concatenate((s_fine, inner + 1e-9, inner - 1e-9))
                kappa = self.curvature(s_fine)
                i = int(np.argmax(np.abs(kappa)))
                result.append(Turn(0, float(chs.wrap_s(s0, self.length)),
                                   float(chs.wrap_s(s0 + span, self.length)),
                                   float(chs.wrap_s(s_fine[i], self.length)),
                                   float(1.0 / abs(kappa[i])), int(np.sign(kappa[i]))))
        result.sort(key=lambda t: t.s_start)
        turns = tuple(t._replace(number=k + 1) for k, t in enumerate(result))
        self._cache[key] = turns
        return turns

    def hausdorff(self, xy: np.ndarray) -> float:
        """Symmetric Hausdorff distance between the centreline and points (N, 2) [m].

        Points to curve: exact, by projection. Curve to points: the curve sampled every
        1 cm, each sample against the 64 points nearest to it in projected abscissa.
        """
        xy = _as_points(xy, "xy")
        s, y = self.to_frenet(xy[:, 0], xy[:, 1])
        order = np.argsort(s)
        s_sorted, pts = s[order], xy[order]
        samples = np.arange(0.0, self.length, 0.01)
        curve = self.position(samples)
        k = min(32, (len(pts) + 1) // 2)
        centre = np.searchsorted(s_sorted, samples)
        d2 = np.full(len(samples), np.inf)
        for off in range(-k, k):
            q = pts[(centre + off) % len(pts)]
            d2 = np.minimum(d2, ((curve - q) ** 2).sum(axis=1))
        return float(max(np.abs(y).max(), math.sqrt(d2.max())))

    # --- constructors --------------------------------------------------------------------
    @classmethod
    def from_points(cls, xy: np.ndarray, *, ds: float = 4.0, name: str = "custom",
                    road_width: float = 5.5, bound_low: float = -1.75,
                    bound_high: float = 1.75) -> Track:
        """Fit a closed CHS to centreline points (N, 2) [m] given in driving order.

        Args:
            xy: (N, 2) points along one lap; a repeated closing point is dropped.
            ds: knot spacing [m] (the paper's 4 m; docs/design.md §2.2).
            name: track label.
            road_width: road width [m].
            bound_low: lower lateral bound on the CoG [m].
            bound_high: upper lateral bound on the CoG [m].

        Returns:
            The fitted track, with ``fit_hausdorff`` set.
        """
        _check_road(float(road_width), float(bound_low), float(bound_high))
        if not (math.isfinite(ds) and ds > 0.0):
            raise ValueError(f"ds must be finite and > 0, got {ds}")
        xy = _as_points(xy, "xy")
        s_knots, points, tangents = _fit_closed_chs(xy, float(ds))
        track = cls(name, s_knots, points, tangents, road_width, bound_low, bound_high)
        return dataclasses.replace(track, fit_hausdorff=track.hausdorff(xy))

    @classmethod
    def from_csv(cls, path: str | os.PathLike, **kw: object) -> Track:
        """Track from a CSV file; lines starting with ``#`` are comments.

        Columns ``s,x,y,tx,ty``: knots written by :meth:`write_knots_csv` (no refit).
        Columns ``x,y`` [m]: centreline points, fitted by :meth:`from_points`. Columns
        ``lat,lon`` [deg]: projected first to a local plane, equirectangular about the mean
        (east = x, north = y; under 1 mm error over a 2 km area).

        Args:
            path: CSV file.
            **kw: passed to :meth:`from_points` (or, for knots, to the constructor).
        """
        cols, comments = _read_csv(path)
        kw.setdefault("name", Path(path).stem)
        try:
            if {"s", "x", "y", "tx", "ty"} <= cols.keys():
                meta = dict(c.split("=", 1) for c in " ".join(comments).split() if "=" in c)
                kw.setdefault("fit_hausdorff", float(meta.get("hausdorff_m", "nan")))
                return cls(s_knots=cols["s"], points=np.column_stack((cols["x"], cols["y"])),
                           tangents=np.column_stack((cols["tx"], cols["ty"])), **kw)
            if {"x", "y"} <= cols.keys():
                xy = np.column_stack((cols["x"], cols["y"]))
            elif {"lat", "lon"} <= cols.keys():
                lat, lon = np.radians(cols["lat"]), np.radians(cols["lon"])
                xy = EARTH_RADIUS * np.column_stack(
                    ((lon - lon.mean()) * math.cos(lat.mean()), lat - lat.mean()))
            else:
                raise ValueError(f"needs columns x,y [m] or lat,lon [deg], got {sorted(cols)}")
            return cls.from_points(xy, **kw)
        except ValueError as exc:
            raise ValueError(f"{path}: {exc}") from None

    @classmethod
    def urban_lap(cls) -> Track:
        """The shipped urban lap (docs/design.md §2.3), loaded from its knots.

        The knots come from :mod:`ga_drive_env.tracks.urban_lap` via ``scripts/make_track.py``.
        """
        return cls.from_csv(URBAN_LAP_KNOTS_CSV, name="urban_lap")

    def write_knots_csv(self, path: str | os.PathLike, comment: str = "") -> None:
        """Write ``s,x,y,tx,ty`` knot rows (closed) that :meth:`from_csv` reads back exactly."""
        header = f"# {comment} hausdorff_m={self.fit_hausdorff:.6f}\n".replace("#  ", "# ")
        rows = np.column_stack((self.s_knots, self.points, self.tangents))
        with open(path, "w", encoding="utf-8") as f:
            f.write(header + "s,x,y,tx,ty\n")
            np.savetxt(f, rows, fmt="%.17g", delimiter=",")


def load_track(spec: str | os.PathLike | Track) -> Track:
    """``"urban_lap"``, a path to a CSV file (:meth:`Track.from_csv`), or a Track itself."""
    if isinstance(spec, Track):
        return spec
    if isinstance(spec, str) and spec == "urban_lap":
        return Track.urban_lap()
    if isinstance(spec, (str, os.PathLike)) and str(spec).lower().endswith(".csv") and (
        Path(spec).is_file()
    ):
        return Track.from_csv(spec)
    raise ValueError(f"track must be 'urban_lap', the path of an existing .csv file or a "
                     f"Track, got {spec!r}")


def _as_points(xy: object, name: str) -> np.ndarray:
    arr = np.array(xy, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"{name} must have shape (N, 2), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite")
    return arr


def _read_csv(path: str | os.PathLike) -> tuple[dict[str, np.ndarray], list[str]]:
    comments: list[str] = []
    rows: list[list[str]] = []
    header: list[str] | None = None
    with open(path, newline="", encoding="utf-8") as f:
        for lineno, row in enumerate(csv.reader(f), start=1):
            if not row or not "".join(row).strip():
                continue
            if row[0].lstrip().startswith("#"):
                comments.append(",".join(row).lstrip()[1:].strip())
            elif header is None:
                header = [c.strip().lower() for c in row]
            elif len(row) != len(header):
                raise ValueError(f"{path}:{lineno}: {len(row)} fields, header has {len(header)}")
            else:
                rows.append(row)
    if header is None:
        raise ValueError(f"{path}: no header line")
    try:
        data = np.array(rows, dtype=float).reshape(len(rows), len(header))
    except ValueError as exc:
        raise ValueError(f"{path}: non-numeric value ({exc})") from None
    if not np.isfinite(data).all():
        bad = int(np.flatnonzero(~np.isfinite(data).all(axis=1))[0])
        raise ValueError(f"{path}: non-finite value in data row {bad + 1}")
    return {name: data[:, i] for i, name in enumerate(header)}, comments


# --- fitting (eq:res_1) ------------------------------------------------------------------
def _fit_closed_chs(xy: np.ndarray, ds: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Knot abscissae (K+1,), positions (K+1, 2) and tangents (K+1, 2) of the fitted CHS."""
    keep = np.concatenate(([True], (np.diff(xy, axis=0) != 0.0).any(axis=1)))
    xy = xy[keep]
    if len(xy) > 1 and (xy[-1] == xy[0]).all():
        xy = xy[:-1]
    if len(xy) < MIN_POINTS:
        raise ValueError(f"xy needs at least {MIN_POINTS} distinct points, got {len(xy)}")
    u, length = _initial_abscissae(xy, ds / 8.0)
    n_seg = int(round(length / ds))
    if n_seg < 4:
        raise ValueError(f"ds = {ds} m leaves {n_seg} segments on a {length:.1f} m lap; need 4")
    for _ in range(2):  # knots at equal arc length: resample, fit, measure, resample
        s_knots = np.linspace(0.0, length, n_seg + 1)
        points = _resample(xy, u, length, s_knots, 0.375 * ds)
        tangents = _fit_tangents(s_knots, points, xy, u)
        seg = _arc_lengths(s_knots, points, tangents, np.arange(n_seg), np.ones(n_seg))
        u = _foot_abscissae(s_knots, points, tangents, seg, xy, exact=True)
        length = float(seg.sum())
    s_knots = np.linspace(0.0, length, n_seg + 1)
    points = _resample(xy, u, length, s_knots, 0.375 * ds)
    tangents = _fit_tangents(s_knots, points, xy, u)
    for _ in range(FIT_ITERATIONS):  # parameter correction, the knots held
        u = _foot_abscissae(s_knots, points, tangents, np.diff(s_knots), xy, exact=False)
        previous, tangents = tangents, _fit_tangents(s_knots, points, xy, u)
        if np.abs(tangents - previous).max() < 1e-5:
            break
    seg = _arc_lengths(s_knots, points, tangents, np.arange(n_seg), np.ones(n_seg))
    return np.concatenate(([0.0], np.cumsum(seg))), points, tangents


def _initial_abscissae(xy: np.ndarray, step: float) -> tuple[np.ndarray, float]:
    """Chord length through points at least ``step`` apart (noise barely inflates it)."""
    raw = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))))
    picks = np.unique(np.searchsorted(raw, np.arange(0.0, raw[-1], step)))
    closed = np.append(picks, 0)
    chords = np.hypot(*np.diff(xy[closed], axis=0).T)
    at_picks = np.concatenate(([0.0], np.cumsum(chords)))
    u = np.interp(raw, np.append(raw[picks], raw[-1] + math.dist(xy[-1], xy[0])), at_picks)
    return u, float(at_picks[-1])


def _resample(xy: np.ndarray, u: np.ndarray, length: float, s_knots: np.ndarray,
              window: float) -> np.ndarray:
    """Knot positions: local quadratic regression in u of the points within ``window``."""
    points = np.empty((len(s_knots), 2))
    for i, c in enumerate(s_knots[:-1]):
        d = (u - c + 0.5 * length) % length - 0.5 * length
        w = window
        sel = np.abs(d) <= w
        while sel.sum() < 5:
            w *= 1.5
            sel = np.abs(d) <= w
        basis = np.column_stack((np.ones(sel.sum()), d[sel], d[sel] ** 2))
        points[i] = np.linalg.lstsq(basis, xy[sel], rcond=None)[0][0]
    points[-1] = points[0]
    return points


def _fit_tangents(s_knots: np.ndarray, points: np.ndarray, xy: np.ndarray,
                  u: np.ndarray) -> np.ndarray:
    """Least-squares tangents dp/ds (eq:res_1), lightly pulled to central differences."""
    n_seg = len(s_knots) - 1
    diag, off, rhs = np.zeros(n_seg), np.zeros(n_seg), np.zeros((n_seg, 2))
    chs.tangent_normal_equations(s_knots, points, u, xy, diag, off, rhs)
    prior = (np.roll(points[:-1], -1, axis=0) - np.roll(points[:-1], 1, axis=0)) / (
        2.0 * np.mean(np.diff(s_knots)))
    lam = 1e-6 * max(float(diag.mean()), 1.0)  # fixes m where no point constrains it
    m = np.empty((n_seg, 2))
    chs.solve_cyclic_tridiagonal(diag + lam, off, rhs + lam * prior, m)
    return np.vstack((m, m[:1]))


def _arc_lengths(s_knots: np.ndarray, points: np.ndarray, tangents: np.ndarray,
                 segments: np.ndarray, t_ends: np.ndarray) -> np.ndarray:
    out = np.empty(len(segments))
    chs.partial_arc_lengths(s_knots, points, tangents, segments.astype(np.int64),
                            t_ends.astype(float), _GAUSS[0], _GAUSS[1], out)
    return out


def _foot_abscissae(s_knots: np.ndarray, points: np.ndarray, tangents: np.ndarray,
                    seg: np.ndarray, xy: np.ndarray, exact: bool) -> np.ndarray:
    """Abscissa of the foot of each of ``xy`` (N, 2) on a spline whose segments are ``seg``.

    ``exact``: true arc length to the foot; else ``s_j + t * seg_j`` from its parameter t.
    """
    out = np.empty_like(xy)
    chs.project_to_frenet(s_knots, points, tangents, xy, out)
    j = np.clip(np.searchsorted(s_knots, out[:, 0], side="right") - 1, 0, len(seg) - 1)
    t = (out[:, 0] - s_knots[j]) / np.diff(s_knots)[j]
    along = _arc_lengths(s_knots, points, tangents, j, t) if exact else t * seg[j]
    return np.concatenate(([0.0], np.cumsum(seg)))[j] + along
