"""Track: the centreline as a closed Cubic Hermite Spline (docs/design.md §2, paper §III-A).

Conventions: the lap is driven counter-clockwise for the shipped urban lap (a user's points
are driven in the order given); ``s`` is arc length from the first knot, wrapped modulo the
lap length L only by :func:`ga_drive_env.kernels.chs.wrap_s`; ``y`` is positive to the left;
``theta_c`` is the centreline heading (eq:CHS_2). Knot tangents are stored per metre
(dp/ds, about unit length), so the eq:CHS_1 tangent of segment j is ``h_j * tangents[j]``.

The road: a nominal ``road_width`` with the planners' bounds ``bound_low``, ``bound_high``
on it, and optionally the distances from the centreline to the left and right edges at
each knot (``width_left``, ``width_right``, linear in s between knots). The bounds follow
the edges with the nominal road's margins: ``b_yh(s) = w_l(s) - (road_width / 2 -
bound_high)`` and ``b_yl(s) = -(w_r(s) - (road_width / 2 + bound_low))`` (docs/design.md §2.4).

Fitting is :mod:`ga_drive_env.tracks.fitting` (the paper's fit, and smoothing for noisy or
sparse surveys), files are :mod:`ga_drive_env.tracks.formats`, and the checks a fitted
track passes are :mod:`ga_drive_env.tracks.quality`.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ga_drive_env.kernels import chs
from ga_drive_env.kernels.chs import wrap_angle
from ga_drive_env.tracks import corners, fitting, formats, quality
from ga_drive_env.tracks.fitting import FitReport
from ga_drive_env.tracks.quality import QualityGate

DATA_DIR = Path(__file__).resolve().parent.parent / "data"
URBAN_LAP_KNOTS_CSV = DATA_DIR / "urban_lap_knots.csv"
"""Knots of the shipped urban lap (:meth:`Track.urban_lap`)."""
URBAN_LAP_SURVEY_CSV = DATA_DIR / "urban_lap_survey.csv"
"""The simulated survey they were fitted to (``tracks.urban_lap.synthesise_survey``)."""
HAUSDORFF_SAMPLES = 100_000
"""Most curve samples of :meth:`Track.hausdorff` (1 cm steps up to a 1 km lap)."""
DEFAULT_MARGIN = 1.0
"""Margin between a road edge and the planners' bound when the bounds are not given: the
urban lap's ``road_width / 2 - bound_high`` [m]."""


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
    """Nominal road width, centred on the centreline [m]: the road's width where
    ``width_left``/``width_right`` are not given, the reference of the bounds' margins, and
    the observation's lateral scale (``road_width / 2``)."""
    bound_low: float = -1.75
    """Planner's lower lateral bound on the CoG on the nominal road, b_yl [m]."""
    bound_high: float = 1.75
    """Planner's upper lateral bound on the CoG on the nominal road, b_yh [m]."""
    fit_hausdorff: float = math.nan
    """Hausdorff distance of the fit to the points it was fitted to [m]; NaN if unknown."""
    width_left: np.ndarray | None = None
    """(K+1,) distance from the centreline to the left road edge at each knot [m], linear in
    s between knots, closed; None: ``road_width / 2`` everywhere."""
    width_right: np.ndarray | None = None
    """(K+1,) distance to the right road edge at each knot [m]; None: ``road_width / 2``."""
    fit_report: FitReport | None = None
    """How the track was fitted and its residual (:meth:`from_points`); None if loaded."""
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
        margins = {"width_left": 0.5 * self.road_width - self.bound_high,
                   "width_right": 0.5 * self.road_width + self.bound_low}
        for name, margin in margins.items():
            if getattr(self, name) is None:
                continue
            w = _closed_array(name, getattr(self, name), 0, s.shape[0])
            if abs(w[-1] - w[0]) > 1e-9 * max(1.0, abs(w[0])):
                raise ValueError(f"Track.{name} must be closed: the last value must equal the "
                                 f"first, got {w[0]} and {w[-1]}")
            w[-1] = w[0]
            worst = int(np.argmin(w))
            if w[worst] <= margin:
                raise ValueError(
                    f"Track.{name} must exceed the bound margin {margin:g} m (road_width / 2 "
                    f"{'-' if name == 'width_left' else '+'} "
                    f"{'bound_high' if name == 'width_left' else 'bound_low'}) everywhere, so "
                    f"that the planners' bound stays inside the road; got {w[worst]:g} m at "
                    f"s = {s[worst]:.1f} m")
            w.setflags(write=False)
            object.__setattr__(self, name, w)

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        for arr in (self.s_knots, self.points, self.tangents, self.width_left,
                    self.width_right):
            if arr is not None:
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

    @property
    def constant_width(self) -> bool:
        """Whether the road is ``road_width`` wide everywhere (no width arrays)."""
        return self.width_left is None and self.width_right is None

    # --- the road ------------------------------------------------------------------------
    def half_widths(self, s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Distances from the centreline to the left and right road edges at ``s`` [m]."""
        s = np.asarray(s, dtype=float)
        sw = np.mod(s, self.length)
        half = np.full(s.shape, 0.5 * self.road_width)
        left = half if self.width_left is None else np.interp(sw, self.s_knots, self.width_left)
        right = (half if self.width_right is None
                 else np.interp(sw, self.s_knots, self.width_right))
        return left, right

    def bounds(self, s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """The planners' lateral bounds ``(b_yl(s), b_yh(s))`` [m]: the edges less the margins.

        Exactly ``bound_low``, ``bound_high`` on a road of constant width.
        """
        s = np.asarray(s, dtype=float)
        left, right = self.half_widths(s)
        low = (np.full(s.shape, float(self.bound_low)) if self.width_right is None
               else -(right - (0.5 * self.road_width + self.bound_low)))
        high = (np.full(s.shape, float(self.bound_high)) if self.width_left is None
                else left - (0.5 * self.road_width - self.bound_high))
        return low, high

    def smallest_radius(self) -> tuple[float, float]:
        """The smallest radius of curvature of the centreline [m] and its abscissa [m]."""
        step = max(0.01, self.length / HAUSDORFF_SAMPLES)
        s = np.concatenate((np.arange(0.0, self.length, step), self.s_knots[:-1] + 1e-9,
                            self.s_knots[1:] - 1e-9))
        kappa = np.abs(self.curvature(s))
        i = int(np.argmax(kappa))
        return float(1.0 / kappa[i]) if kappa[i] > 0.0 else math.inf, float(s[i] % self.length)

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

    def _heading_curvature(self, s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        shape, out = self._evaluate(s)
        theta, kappa = np.empty(len(out)), np.empty(len(out))
        chs.spline_heading_curvature(out, theta, kappa)
        return theta.reshape(shape), kappa.reshape(shape)

    def heading(self, s: np.ndarray | float) -> np.ndarray:
        """Centreline heading theta_c = atan2(Y'_s, X'_s) in (-pi, pi] [rad] (eq:CHS_2)."""
        return self._heading_curvature(s)[0]

    def curvature(self, s: np.ndarray | float) -> np.ndarray:
        """Curvature theta'_cs [1/m], positive turning left (eq:CHS_2)."""
        return self._heading_curvature(s)[1]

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
            theta unwrapped so that ``theta[-1] = theta[0] + 2 pi * winding``, and the
            widening of each road edge beyond ``road_width / 2`` sampled alike (the (1,)
            zero :data:`~ga_drive_env.kernels.chs.NO_WIDTH_OFFSET` on a constant road).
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
            offsets = [chs.NO_WIDTH_OFFSET, chs.NO_WIDTH_OFFSET]
            if not self.constant_width:  # widening of each edge beyond road_width / 2
                left, right = self.half_widths(np.append(s, 0.0))
                offsets = [left - 0.5 * self.road_width, right - 0.5 * self.road_width]
                for arr in offsets:
                    arr.setflags(write=False)
            self._cache[key] = chs.TrackTable(self.length, ds, theta, kappa, *offsets)
        return self._cache[key]

    def edges(self, spacing: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
        """Left and right road edges, each (M, 2) [m] and closed, every ``spacing`` [m]."""
        s = np.linspace(0.0, self.length, int(math.ceil(self.length / spacing)) + 1)
        left, right = self.half_widths(s)
        return self.to_global(s, left), self.to_global(s, -right)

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
        1 cm (at most ``HAUSDORFF_SAMPLES`` samples), each sample against the 64 points
        nearest to it in projected abscissa.
        """
        xy = _as_points(xy, "xy")
        s, y = self.to_frenet(xy[:, 0], xy[:, 1])
        order = np.argsort(s)
        s_sorted, pts = s[order], xy[order]
        samples = np.arange(0.0, self.length, max(0.01, self.length / HAUSDORFF_SAMPLES))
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
                    road_width: float | None = None, bound_low: float | None = None,
                    bound_high: float | None = None, width_left: np.ndarray | None = None,
                    width_right: np.ndarray | None = None, smoothing: float | None = None,
                    min_radius: float = corners.DEFAULT_MIN_RADIUS,
                    gate: QualityGate | None = None) -> Track:
        """Fit a closed CHS to centreline points (N, 2) [m] given in driving order.

        The fit is :func:`ga_drive_env.tracks.fitting.fit_centreline` (docs/design.md §2.2);
        the result must pass ``gate`` (:mod:`ga_drive_env.tracks.quality`).

        Args:
            xy: (N, 2) points along one lap; duplicates, a repeated closing point and a
                tail that retraces the start are dropped.
            ds: knot spacing [m] (the paper's 4 m).
            name: track label.
            road_width: nominal road width [m]; default 5.5, or with widths given their
                mean ``width_left + width_right``.
            bound_low: lower lateral bound on the CoG on the nominal road [m]; default
                ``-(road_width / 2 - DEFAULT_MARGIN)``.
            bound_high: upper bound [m]; default ``road_width / 2 - DEFAULT_MARGIN``.
            width_left: (N,) distance from each point to the left road edge [m], or None.
            width_right: (N,) distance from each point to the right road edge [m], or None.
            smoothing: smoothing length [m]: None (default) decides from the points' noise
                and spacing, 0 fits the points directly (the paper's fit), > 0 smooths
                them with this length first.
            min_radius: radius the corners of a clean polyline (OSM, CAD, a resampled
                centreline: noise under 5 mm) are rounded to before the fit, where they
                turn tighter than it [m]; default 5, 0 fits the corners as they are. The
                corners rounded are in ``fit_report.corners``.
            gate: the checks the track must pass; default :class:`QualityGate()`.

        Returns:
            The fitted track, with ``fit_hausdorff`` and ``fit_report`` set.

        Raises:
            ValueError: bad arguments, or a track that fails the gate (what, and where).
        """
        gate = QualityGate() if gate is None else gate
        if not (math.isfinite(ds) and ds > 0.0):
            raise ValueError(f"ds must be finite and > 0, got {ds}")
        if smoothing is not None and not (math.isfinite(smoothing) and smoothing >= 0.0):
            raise ValueError(f"smoothing must be None or a length >= 0 [m], got {smoothing}")
        if not (math.isfinite(min_radius) and min_radius >= 0.0):
            raise ValueError(f"min_radius must be a length >= 0 [m], got {min_radius}")
        xy = _as_points(xy, "xy")
        widths = []
        for label, w in (("width_left", width_left), ("width_right", width_right)):
            if w is not None:
                w = np.array(w, dtype=float)
                if w.shape != (len(xy),) or not (np.isfinite(w).all() and (w > 0.0).all()):
                    raise ValueError(f"{label} must be (N,) = ({len(xy)},) finite and > 0, got "
                                     f"shape {w.shape}")
            widths.append(w)
        if road_width is None:
            given = [w for w in widths if w is not None]
            road_width = 5.5 if not given else float(np.mean(sum(given) * (2.0 / len(given))))
        half = 0.5 * float(road_width) - DEFAULT_MARGIN
        bound_low = -half if bound_low is None else bound_low
        bound_high = half if bound_high is None else bound_high
        _check_road(float(road_width), float(bound_low), float(bound_high))
        fit = fitting.fit_centreline(xy, float(ds), smoothing, gate.max_closing_gap,
                                     float(min_radius))
        quality.check_fit(fit.report, gate)
        knot_w = [None if w is None else fitting.knot_widths(fit.s_used, w[fit.used], fit.s_knots)
                  for w in widths]
        track = cls(name, fit.s_knots, fit.points, fit.tangents, road_width, bound_low,
                    bound_high, width_left=knot_w[0], width_right=knot_w[1],
                    fit_report=fit.report)
        quality.check_track(track, gate)
        return dataclasses.replace(track, fit_hausdorff=track.hausdorff(xy[fit.used]))

    @classmethod
    def from_file(cls, path: str | os.PathLike, **kw: object) -> Track:
        """Track from a centreline file of any format, by its suffix (:mod:`.formats`).

        Knot rows ``s,x,y,tx,ty`` (written by :meth:`write_knots_csv`) are read back exactly,
        with no refit and no gate; points (``x,y`` [m], ``lat,lon`` [deg] projected on the
        WGS84 local tangent plane, the racetrack database's ``x_m,y_m,w_tr_right_m,
        w_tr_left_m``, GPX tracks) are fitted by :meth:`from_points`, with their widths.

        Args:
            path: the file.
            **kw: passed to :meth:`from_points` (or, for knots, to the constructor).

        Raises:
            ValueError: naming the file, what is wrong and where.
        """
        return cls._from_centreline(formats.read_centreline(path), path, kw)

    @classmethod
    def from_csv(cls, path: str | os.PathLike, **kw: object) -> Track:
        """Track from a CSV centreline file, whatever its suffix; else as :meth:`from_file`."""
        return cls._from_centreline(formats.read_centreline(path, formats.CSV), path, kw)

    @classmethod
    def _from_centreline(cls, line: formats.Centreline, path: str | os.PathLike,
                         kw: dict) -> Track:
        kw.setdefault("name", Path(path).stem)
        try:
            if line.knots is not None:
                cols = line.knots
                kw.setdefault("fit_hausdorff", float(line.meta.get("hausdorff_m", "nan")))
                for key in ("road_width", "bound_low", "bound_high"):
                    if f"{key}_m" in line.meta:
                        kw.setdefault(key, float(line.meta[f"{key}_m"]))
                return cls(s_knots=cols["s"], points=line.xy,
                           tangents=np.column_stack((cols["tx"], cols["ty"])),
                           width_left=cols.get("w_left"), width_right=cols.get("w_right"),
                           **kw)
            if line.width_left is not None:
                kw.setdefault("width_left", line.width_left)
                kw.setdefault("width_right", line.width_right)
            return cls.from_points(line.xy, **kw)
        except ValueError as exc:
            raise ValueError(f"{path}: {exc}") from None

    @classmethod
    def urban_lap(cls) -> Track:
        """The shipped urban lap (docs/design.md §2.3), loaded from its knots.

        The knots come from :mod:`ga_drive_env.tracks.urban_lap` via ``scripts/make_track.py``.
        """
        return cls.from_csv(URBAN_LAP_KNOTS_CSV, name="urban_lap")

    def write_knots_csv(self, path: str | os.PathLike, comment: str = "") -> None:
        """Write ``s,x,y,tx,ty`` knot rows (closed) that :meth:`from_csv` reads back exactly.

        A road of varying width adds the columns ``w_left,w_right``; a nominal road other
        than the default 5.5 m (bounds +-1.75 m) is written in the comment line.
        """
        road = ("" if (self.road_width, self.bound_low, self.bound_high) == (5.5, -1.75, 1.75)
                else f" road_width_m={self.road_width!r} bound_low_m={self.bound_low!r} "
                     f"bound_high_m={self.bound_high!r}")
        header = f"# {comment} hausdorff_m={self.fit_hausdorff:.6f}{road}\n".replace("#  ", "# ")
        columns = [self.s_knots, self.points, self.tangents]
        names = "s,x,y,tx,ty"
        if not self.constant_width:
            columns += list(self.half_widths(self.s_knots))
            names += ",w_left,w_right"
        with open(path, "w", encoding="utf-8") as f:
            f.write(header + names + "\n")
            np.savetxt(f, np.column_stack(columns), fmt="%.17g", delimiter=",")


@cache
def _urban_lap_centreline() -> tuple[np.ndarray, np.ndarray]:
    lap = Track.urban_lap()
    return lap.s_knots, lap.points


def is_urban_lap(track: Track) -> bool:
    """Whether ``track`` has the shipped urban lap's centreline (knot abscissae and positions).

    Its name, road width and bounds do not matter: the scenarios' abscissae are laid out on
    this centreline (:func:`ga_drive_env.scenarios.check_scenario_on_track`).
    """
    s_knots, points = _urban_lap_centreline()
    return (track.s_knots.shape == s_knots.shape and np.array_equal(track.s_knots, s_knots)
            and np.array_equal(track.points, points))


def load_track(spec: str | os.PathLike | Track) -> Track:
    """The track a spec names: ``"urban_lap"``, ``"procedural:<seed>"``, ``"osm:..."``, a file.

    A Track is returned as it is. ``"procedural:<seed>"`` is
    :func:`ga_drive_env.tracks.procedural.procedural_track`,
    ``"osm:PATH@LAT,LON"`` the block of an OpenStreetMap extract at that point
    (:func:`ga_drive_env.tracks.osm.block_track`; PATH may name a file shipped in
    ``ga_drive_env/data/osm/``), a file is read by :meth:`Track.from_file`.
    """
    from ga_drive_env.tracks import osm, procedural  # they build on Track

    if isinstance(spec, Track):
        return spec
    if isinstance(spec, str) and spec == "urban_lap":
        return Track.urban_lap()
    if isinstance(spec, str) and (seed := procedural.seed_of(spec)) is not None:
        return procedural.procedural_track(seed)
    if isinstance(spec, str) and (block := osm.parse_spec(spec)) is not None:
        return osm.block_track(*block)
    if isinstance(spec, (str, os.PathLike)) and Path(spec).suffix.lower() in formats.suffixes() \
            and Path(spec).is_file():
        return Track.from_file(spec)
    raise ValueError(f"track must be 'urban_lap', '{procedural.PREFIX}N' (N a seed in [0, "
                     f"{procedural.SEED_MAX}]), '{osm.PREFIX}PATH@LAT,LON', the path of an "
                     f"existing "
                     f"{formats.suffixes_text()} file or a Track, got {spec!r}")


def _as_points(xy: object, name: str) -> np.ndarray:
    arr = np.array(xy, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"{name} must have shape (N, 2), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite")
    return arr
