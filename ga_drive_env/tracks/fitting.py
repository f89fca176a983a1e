"""The fit of a closed CHS to centreline points (docs/design.md §2.2, paper eq:res_1).

:func:`fit_closed_chs` is the paper's fit, for a dense, precise survey:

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

:func:`fit_centreline` is what :meth:`ga_drive_env.tracks.track.Track.from_points` calls:
it cleans the points, decides whether they need smoothing first
(:mod:`ga_drive_env.tracks.smoothing`), runs the paper's fit on them or on dense samples of
the smoothed curve, and reports the residual of the points to the result (:class:`FitReport`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ga_drive_env.kernels import chs
from ga_drive_env.tracks import corners, smoothing
from ga_drive_env.tracks.corners import RoundedCorner

MIN_POINTS = 10
"""Fewest distinct centreline points a fit accepts."""
FIT_ITERATIONS = 20
"""Most parameter-correction passes of the fit; they stop once no tangent moves 1e-5."""
MAX_KNOTS = 20_000
"""Most knots of a fitted lap (80 km at 4 m): a lap in the wrong units fails at once."""
NOISE_FLOOR = 0.02
"""Noise per axis up to which points are fitted directly (the paper's rig: 2 cm) [m]."""
DIRECT_MAX_RESIDUAL = 0.3
"""A direct fit whose farthest point is farther than this (and 10 sigma) is redone with
smoothing and outlier rejection [m]."""
CLOSING_POINTS = 5
"""The closing gap is the shortest distance between the last and the first this many points."""
_GAUSS = np.polynomial.legendre.leggauss(16)


class FitReport(NamedTuple):
    """How a track was fitted to its points, and how well (:meth:`Track.from_points`)."""

    method: str
    """``"direct"``: the paper's fit on the points; ``"smoothed"``: on a smoothing spline."""
    n_points: int
    """Points given."""
    n_used: int
    """Points the residual is measured on: given minus duplicates, trimmed and outliers."""
    n_outliers: int
    """Points left out as outliers."""
    n_trimmed: int
    """Points at the end of the log that retraced its start, dropped."""
    noise: float
    """Estimated noise per axis of the points (:func:`smoothing.noise_sigma`) [m]."""
    smoothing: float
    """Smoothing length of the spline [m]; 0 for a direct fit."""
    rms_residual: float
    """Root mean square distance of the used points to the centreline [m]."""
    max_residual: float
    """Largest distance of a used point to the centreline [m]."""
    max_residual_s: float
    """Abscissa of the foot of that point [m]."""
    corners: tuple[RoundedCorner, ...] = ()
    """Corners of a clean polyline rounded to ``min_radius`` before the fit
    (:mod:`ga_drive_env.tracks.corners`), in driving order; their points count in the
    residual."""

    def summary(self) -> str:
        """One line for logs."""
        rounded = "" if not self.corners else (
            f", {len(self.corners)} corners rounded to {self.corners[0].radius:g} m (points "
            f"moved up to {max(c.displacement for c in self.corners):.2f} m)")
        return (f"{self.method} fit of {self.n_used}/{self.n_points} points "
                f"({self.n_outliers} outliers, {self.n_trimmed} trimmed), noise "
                f"{self.noise:.3f} m, smoothing {self.smoothing:.2f} m, residual rms "
                f"{self.rms_residual:.3f} m, max {self.max_residual:.3f} m at s = "
                f"{self.max_residual_s:.1f} m{rounded}")


class FitResult(NamedTuple):
    """What :func:`fit_centreline` returns."""

    s_knots: np.ndarray
    points: np.ndarray
    tangents: np.ndarray
    report: FitReport
    used: np.ndarray
    """(n_used,) indices of the given points the residual was measured on."""
    s_used: np.ndarray
    """(n_used,) abscissae of their feet on the centreline [m]."""


def project(s_knots: np.ndarray, points: np.ndarray, tangents: np.ndarray, xy: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray]:
    """Foot abscissae (N,) and signed lateral offsets (N,) of points on a closed CHS [m]."""
    out = np.empty_like(xy)
    chs.project_to_frenet(s_knots, points, tangents, np.ascontiguousarray(xy), out)
    return out[:, 0], out[:, 1]


def fit_centreline(xy: np.ndarray, ds: float, smoothing_length: float | None,
                   max_closing_gap: float = math.inf,
                   min_radius: float = corners.DEFAULT_MIN_RADIUS) -> FitResult:
    """Clean, smooth if needed, fit the paper's CHS and measure the residual.

    Args:
        xy: (N, 2) finite points in driving order [m].
        ds: knot spacing [m].
        smoothing_length: None (decide: the paper's fit straight on the points if their
            noise is at most :data:`NOISE_FLOOR` and their median spacing at most ``ds/8``,
            else a smoothing spline with cross-validated smoothing); 0 (always the paper's
            fit on the points); a length > 0 (always a smoothing spline with this smoothing
            length) [m].
        max_closing_gap: the path must end within this distance of its start (or within 3
            median spacings) [m].
        min_radius: the corners of clean points (noise at most
            :data:`corners.CLEAN_NOISE`) tighter than this are rounded to it first
            (:func:`corners.round_corners`), whatever ``smoothing_length``; 0 leaves them [m].

    Raises:
        ValueError: too few distinct points, a path that does not close, a lap needing
            more than :data:`MAX_KNOTS` knots, corners that cannot be rounded.
    """
    n_given = len(xy)
    sigma0 = smoothing.noise_sigma(xy)
    spacing0 = smoothing.median_spacing(xy) if n_given > 1 else 0.0
    index, n_trimmed = smoothing.clean_points(xy, 5.0 * sigma0 + 2.0 * spacing0 + 0.5)
    pts = xy[index]
    if len(pts) < MIN_POINTS:
        raise ValueError(f"xy needs at least {MIN_POINTS} distinct points, got {len(pts)}")
    sigma = smoothing.noise_sigma(pts)
    spacing = smoothing.median_spacing(pts)
    # the closest pair among the last and first few points: one outlier at an end is no gap
    ends = np.hypot(*(pts[-CLOSING_POINTS:, None, :] - pts[None, :CLOSING_POINTS, :]).T)
    gap = float(ends.min())
    limit = max(max_closing_gap, 3.0 * spacing)
    if gap > limit:
        raise ValueError(
            f"the path does not close: it ends at ({pts[-1, 0]:.2f}, {pts[-1, 1]:.2f}), "
            f"{gap:.2f} m from where it starts ({pts[0, 0]:.2f}, {pts[0, 1]:.2f}), more than "
            f"max_closing_gap = {max_closing_gap:g} m (and 3 point spacings, {3 * spacing:.2f} "
            f"m); give one closed lap, or raise QualityGate.max_closing_gap to bridge the gap")
    rounding = None
    found: tuple[RoundedCorner, ...] = ()  # corners rounded, and where their fillets end
    ends = [np.zeros((0, 2, 2))]
    if min_radius > 0.0 and sigma <= corners.CLEAN_NOISE:
        rounding = corners.round_corners(pts, min_radius)
        if rounding.corners:
            pts = rounding.points
            sigma, spacing = smoothing.noise_sigma(pts), smoothing.median_spacing(pts)
            found, ends = rounding.corners, [rounding.ends]
    u0, length0 = smoothing.initial_abscissae(pts, sigma)
    check_knot_count(length0, ds)
    direct = smoothing_length == 0.0 or (
        smoothing_length is None and sigma <= NOISE_FLOOR and spacing <= ds / 8.0)
    outliers = np.zeros(len(pts), dtype=bool)
    ell = 0.0
    if direct:
        s_knots, points, tangents = fit_closed_chs(pts, ds)
        _, y = project(s_knots, points, tangents, pts)
        if smoothing_length is None and np.abs(y).max() > max(DIRECT_MAX_RESIDUAL, 10 * sigma):
            direct = False  # outliers in a precise survey: smooth and reject them
    if not direct:
        smooth = smoothing.smooth_closed(pts, ds, sigma, smoothing_length or None, u0, length0)
        outliers, ell = smooth.outliers, smooth.smoothing
        samples = smooth.samples
        if min_radius > 0.0:  # the smoothed curve is clean: round what is still too tight
            rounded_samples = corners.round_corners(samples, min_radius)
            samples = rounded_samples.points
            found += rounded_samples.corners
            ends.append(rounded_samples.ends)
        check_knot_count(float(np.hypot(*np.diff(samples, axis=0).T).sum()), ds)
        s_knots, points, tangents = fit_closed_chs(samples, ds)
    if rounding is not None and rounding.corners:
        # every given point counts, those a fillet replaced too; outliers map back
        kept = np.ones(len(index), dtype=bool)
        kept[rounding.source[outliers & (rounding.source >= 0)]] = False
        used = index[kept]
    else:
        used = index[~outliers]
    rounded: tuple[RoundedCorner, ...] = ()
    if found:
        s_corner, _ = project(s_knots, points, tangents, np.array([(c.x, c.y) for c in found]))
        s_ends, _ = project(s_knots, points, tangents, np.vstack(ends).reshape(-1, 2))
        rounded = tuple(sorted(
            (c._replace(s=float(s), fitted_radius=_smallest_radius(s_knots, points, tangents,
                                                                   *pair))
             for c, s, pair in zip(found, s_corner, s_ends.reshape(-1, 2), strict=True)),
            key=lambda c: c.s))
    s_used, y = project(s_knots, points, tangents, xy[used])
    worst = int(np.argmax(np.abs(y)))
    report = FitReport("direct" if direct else "smoothed", n_given, len(used),
                       int(outliers.sum()), n_trimmed, sigma, ell,
                       float(np.sqrt(np.mean(y * y))), float(abs(y[worst])),
                       float(s_used[worst]), rounded)
    return FitResult(s_knots, points, tangents, report, used, s_used)


def _smallest_radius(s_knots: np.ndarray, points: np.ndarray, tangents: np.ndarray,
                     s_from: float, s_to: float) -> float:
    """Smallest radius of curvature of a closed CHS from ``s_from`` to ``s_to`` (wrapping) [m]."""
    span = (s_to - s_from) % float(s_knots[-1])
    s = s_from + np.linspace(0.0, span, max(int(math.ceil(span / 0.01)), 2))
    derivatives = np.empty((len(s), 6))
    chs.evaluate_chs(s_knots, points, tangents, s, derivatives)
    theta, kappa = np.empty(len(s)), np.empty(len(s))
    chs.spline_heading_curvature(derivatives, theta, kappa)
    return float(1.0 / np.abs(kappa).max())


def check_knot_count(length: float, ds: float) -> None:
    """Raise if a lap of ``length`` [m] needs more than :data:`MAX_KNOTS` knots at ``ds``."""
    n = length / ds
    if not math.isfinite(n) or n > MAX_KNOTS:
        raise ValueError(
            f"the points span a {length:.4g} m lap, which needs {n:.4g} knots at ds = {ds:g} m; "
            f"the most is {MAX_KNOTS} ({MAX_KNOTS * ds / 1000:g} km): check the units (degrees "
            f"given as metres?) or pass a larger ds")


def knot_widths(s_points: np.ndarray, widths: np.ndarray, s_knots: np.ndarray) -> np.ndarray:
    """Road widths at the knots (K+1,) from widths (N,) at point abscissae (N,) [m].

    Each knot takes the mean of the points within half a knot spacing of it; a knot with
    none takes the periodic linear interpolation between its neighbouring points.
    """
    length = float(s_knots[-1])
    order = np.argsort(s_points)
    s, w = s_points[order], widths[order]
    s_ext = np.concatenate((s - length, s, s + length))
    w_ext = np.concatenate((w, w, w))
    csum = np.concatenate(([0.0], np.cumsum(w_ext)))
    half = 0.5 * float(np.min(np.diff(s_knots)))
    lo = np.searchsorted(s_ext, s_knots - half, side="left")
    hi = np.searchsorted(s_ext, s_knots + half, side="right")
    count = hi - lo
    mean = (csum[hi] - csum[lo]) / np.maximum(count, 1)
    out = np.where(count > 0, mean, np.interp(s_knots, s_ext, w_ext))
    out[-1] = out[0]
    return out


def fit_closed_chs(xy: np.ndarray, ds: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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
    """Knot positions: local quadratic regression in u of the points within ``window``.

    Each knot's points are found in ``u`` sorted (O(log N) per knot, not O(N)), then kept
    in their given order, so the regression is the same as over a mask of all points.
    """
    points = np.empty((len(s_knots), 2))
    order = np.argsort(np.mod(u, length), kind="stable")
    u_sorted = np.mod(u, length)[order]
    slack = 1e-6 * (1.0 + length)
    for i, c in enumerate(s_knots[:-1]):
        w = window
        while True:
            near = _near(order, u_sorted, c, w + slack, length)
            d = (u[near] - c + 0.5 * length) % length - 0.5 * length
            inside = np.abs(d) <= w
            if inside.sum() >= 5:
                break
            w *= 1.5
        basis = np.column_stack((np.ones(inside.sum()), d[inside], d[inside] ** 2))
        points[i] = np.linalg.lstsq(basis, xy[near[inside]], rcond=None)[0][0]
    points[-1] = points[0]
    return points


def _near(order: np.ndarray, u_sorted: np.ndarray, c: float, r: float, length: float
          ) -> np.ndarray:
    """Indices (ascending) of the points whose wrapped ``u`` is within ``r`` of ``c``."""
    if r >= 0.5 * length:
        return np.arange(len(order))
    spans = [(c - r, c + r)]
    if c - r < 0.0:
        spans.append((c - r + length, length))
    if c + r > length:
        spans.append((0.0, c + r - length))
    parts = [order[np.searchsorted(u_sorted, lo, "left"):np.searchsorted(u_sorted, hi, "right")]
             for lo, hi in spans]
    return np.unique(np.concatenate(parts))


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
