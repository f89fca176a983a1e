"""Noisy and sparse surveys: clean, estimate the noise, smooth to a closed curve.

See docs/design.md §2.2.

The paper's fit (:mod:`ga_drive_env.tracks.fitting`) assumes a dense survey with centimetre
noise, like its RTK rig's. A GNSS log without RTK has 0.3-1 m of noise per axis, so
consecutive points are out of order along the road and chord lengths add up to several
times the lap; a sparse one (a point every 5 m) has fewer points than knots. For those the
points are first smoothed into a closed curve, and the paper's fit then runs on dense
samples of that curve:

1. :func:`clean_points`: consecutive duplicates dropped, the end of a log that runs past
   its start trimmed (non-finite rows are refused before).
2. :func:`noise_sigma`: the noise per axis, from the median absolute fourth difference of
   consecutive points (blind to any cubic, so to the road's own shape at any sampling
   that resolves it).
3. :func:`smooth_closed`: a periodic cubic smoothing spline ``f(u)`` on uniform knots
   every ``ds / 4`` (a penalised regression spline: least squares plus
   ``lambda * integral |f''(u)|^2 du``, as scipy's ``make_smoothing_spline``, made
   periodic). ``lambda = rho * ell^4`` with ``rho`` the points per metre, so that ``ell``,
   the smoothing length, is about the half-width of the spline's equivalent kernel; it is
   chosen by generalised cross-validation (Craven & Wahba) unless given. The parameter
   ``u`` starts as the chord length of a running mean of the points (long enough to
   average the noise away); after each fit every point is moved to the abscissa of its
   foot on the fitted curve (searched only near its previous one), so ``u`` becomes arc
   length and the points' order along the road is the curve's, not the log's. Points
   farther than ``OUTLIER_FACTOR`` robust standard deviations (and ``OUTLIER_FLOOR``) from
   the curve are outliers and are left out of the next pass. The first pass uses a
   fixed, generous smoothing length (``max(ds / 2, 4 sigma + 1 m)``), so that outliers are
   found before cross-validation (passes 2 and 3) sees the data; a pass that changes the
   lap's length by more than ``RUNAWAY`` is discarded and the smoothing doubled.

Every loop here has a fixed bound (``MAX_PASSES``, ``MAX_BASIS``), so a bad input ends in
an error or a poor fit that the quality gate reports, never in a run-away.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.optimize import minimize_scalar
from scipy.spatial import cKDTree

from ga_drive_env.kernels import chs
from ga_drive_env.tracks import banded

MAX_PASSES = 6
"""Most fit-and-reparametrise passes of :func:`smooth_closed` [-]."""
MAX_BASIS = 1200
"""Most spline coefficients per axis; longer laps get a coarser basis (5 m at 6 km) [-]."""
OUTLIER_FACTOR = 6.0
"""A point farther from the curve than this many robust standard deviations is an outlier."""
OUTLIER_FLOOR = 0.3
"""... and farther than this [m] (so a noise-free survey has no outliers from fit error)."""
SMOOTHING_PAD = 100.0
"""The fit runs on the lap with this much of it repeated at either end, so that the seam at
s = 0 sees data on both sides, as any other point does [m]."""
SMOOTHING_RANGE = (0.05, 60.0)
"""Smoothing lengths searched by cross-validation [m]."""
MAX_DOF_FRACTION = 0.8
"""Cross-validation considers fits with at most this many degrees of freedom per point [-]."""
DENSE_STEP = 0.05
"""Step of the dense samples used for feet and arc length [m]."""
MAX_DENSE = 2_000_000
"""Most dense samples (a 100 km lap at 5 cm) [-]."""
RUNAWAY = 1.25
"""A pass that changes the lap length by more than this factor is discarded [-]."""
_GAUSS2 = (0.5 - 0.5 / math.sqrt(3.0), 0.5 + 0.5 / math.sqrt(3.0))


class SmoothResult(NamedTuple):
    """What :func:`smooth_closed` returns."""

    samples: np.ndarray
    """(M, 2) the smoothed closed curve at equal arc-length steps, first not repeated [m]."""
    smoothing: float
    """Smoothing length ell used [m]."""
    outliers: np.ndarray
    """(N,) bool, the points left out as outliers."""
    passes: int
    """Fit-and-reparametrise passes run."""


def clean_points(xy: np.ndarray, tolerance: float) -> tuple[np.ndarray, int]:
    """Drop consecutive duplicates and a closing duplicate; trim a log that overruns its start.

    A lap logged past its start ends with points that retrace the first ones. The tail after
    the last quarter's closest approach to the first point is dropped if it lies within
    ``tolerance`` [m] of the first quarter of the points and reaches more than ``tolerance``
    past the start (a log that just closes is left as it is).

    Returns:
        The indices (n,) of the points kept, in order, and the number of trailing points
        trimmed.
    """
    if len(xy) == 0:
        return np.zeros(0, dtype=np.int64), 0
    index = np.flatnonzero(np.concatenate(([True], (np.diff(xy, axis=0) != 0.0).any(axis=1))))
    if len(index) > 1 and (xy[index[-1]] == xy[index[0]]).all():
        index = index[:-1]
    pts = xy[index]
    n = len(pts)
    if n < 16:
        return index, 0
    quarter = n // 4
    tail = np.arange(n - quarter, n)
    closest = int(tail[np.argmin(np.hypot(*(pts[tail] - pts[0]).T))])
    after = pts[closest + 1:]
    if len(after) == 0 or np.hypot(*(after - pts[0]).T).max() <= tolerance:
        return index, 0
    dist, _ = cKDTree(pts[:quarter]).query(after)
    if dist.max() > tolerance:
        return index, 0
    return index[:closest + 1], n - closest - 1


def noise_sigma(xy: np.ndarray) -> float:
    """Noise per axis of consecutive points (N, 2) [m]: MAD of their fourth differences.

    The fourth difference of white noise has variance 70 sigma^2 and that of any cubic is
    zero, so the road's shape barely shows at any sampling that resolves it.
    """
    if len(xy) < 6:
        return 0.0
    d = xy[:-4] - 4.0 * xy[1:-3] + 6.0 * xy[2:-2] - 4.0 * xy[3:-1] + xy[4:]
    return float(np.median(np.abs(d)) / (0.6745 * math.sqrt(70.0)))


def median_spacing(xy: np.ndarray) -> float:
    """Median distance between consecutive points (closing pair included) [m]."""
    return float(np.median(np.hypot(*np.diff(np.vstack((xy, xy[:1])), axis=0).T)))


def road_step(xy: np.ndarray, sigma: float) -> float:
    """Distance along the road between consecutive points (N, 2) with noise ``sigma`` [m].

    Their spacing overstates it when the noise is larger than the step (0.1 m steps with
    1 m of noise measure 1.6 m apart): over a lag of ``k`` points the mean squared
    displacement is ``(k h)^2 + 4 sigma^2``, so ``k`` doubles until the motion dominates
    (100 sigma^2) and ``h`` follows from that lag.
    """
    n = len(xy)
    k = 1
    while True:
        d2 = float(np.median(((np.roll(xy, -k, axis=0) - xy) ** 2).sum(axis=1)))
        if d2 > 100.0 * sigma**2 or 2 * k > n // 8:
            break
        k *= 2
    return max(math.sqrt(max(d2 - 4.0 * sigma**2, 0.0)) / k, 1e-12)


def initial_abscissae(xy: np.ndarray, sigma: float) -> tuple[np.ndarray, float]:
    """Chord length ``u`` (N,) of a running mean of the points and the lap length it gives [m].

    The mean runs over ``2 w + 1`` consecutive points (cyclically), spanning about ten noise
    standard deviations of road (:func:`road_step`), so that the noise adds little to each
    chord.
    """
    n = len(xy)
    h = road_step(xy, sigma)
    w = int(min(math.ceil(5.0 * sigma / h), n // 8))
    if w > 0:
        padded = np.vstack((xy[-w:], xy, xy[:w]))
        total = np.cumsum(np.vstack((np.zeros((1, 2)), padded)), axis=0)
        mean = (total[2 * w + 1:] - total[:-2 * w - 1]) / (2 * w + 1)
    else:
        mean = xy
    chords = np.hypot(*np.diff(np.vstack((mean, mean[:1])), axis=0).T)
    u = np.concatenate(([0.0], np.cumsum(chords)))
    return u[:-1], float(u[-1])


class _Basis(NamedTuple):
    """Uniform cubic B-splines on ``[start, start + n_cells * step)``, ``n_cells + 3`` of them."""

    start: float
    step: float
    n_cells: int


def _cells(u: np.ndarray, basis: _Basis) -> tuple[np.ndarray, np.ndarray]:
    """Cell (N,) of each abscissa and the weights (N, 4) of coefficients ``cell .. cell + 3``."""
    x = (u - basis.start) / basis.step
    i = np.clip(np.floor(x).astype(np.int64), 0, basis.n_cells - 1)
    t = x - i
    weights = np.column_stack(((1.0 - t) ** 3 / 6.0, (3.0 * t**3 - 6.0 * t**2 + 4.0) / 6.0,
                               (-3.0 * t**3 + 3.0 * t**2 + 3.0 * t + 1.0) / 6.0, t**3 / 6.0))
    return i, weights


def _evaluate(coef: np.ndarray, u: np.ndarray, basis: _Basis) -> np.ndarray:
    """Spline values (N, 2) at ``u`` for coefficients (M, 2)."""
    i, w = _cells(u, basis)
    return sum(w[:, a, None] * coef[i + a] for a in range(4))


def _normal_equations(u: np.ndarray, xy: np.ndarray, basis: _Basis
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Upper bands (M, 4) of ``G = B^T B`` and of the penalty P, and ``B^T xy`` (M, 2).

    P is ``integral f''(u)^2 du`` as a quadratic form in the coefficients, exact (f'' is
    linear on a cell, so two Gauss points integrate its square exactly).
    """
    m = basis.n_cells + 3
    i, w = _cells(u, basis)
    gram = np.zeros((m, 4))
    rhs = np.zeros((m, 2))
    q = np.zeros((4, 4))
    for t in _GAUSS2:
        v = np.array([1.0 - t, 3.0 * t - 2.0, 1.0 - 3.0 * t, t])
        q += 0.5 * np.outer(v, v)
    q /= basis.step**3
    pen = np.zeros((m, 4))
    cells = np.arange(basis.n_cells)
    for a in range(4):
        np.add.at(rhs, i + a, w[:, a, None] * xy)
        for b in range(a, 4):
            np.add.at(gram[:, b - a], i + a, w[:, a] * w[:, b])
            pen[cells + a, b - a] += q[a, b]
    return gram, pen, rhs


def _solve(gram: np.ndarray, pen: np.ndarray, rhs: np.ndarray, lam: float
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Coefficients (M, 2) of ``(G + lam P) c = rhs``, and the LDL^T factors."""
    ab = gram + lam * pen
    ab[:, 0] += 1e-12 * max(float(ab[:, 0].max()), 1.0)  # a coefficient with no support
    lower = np.empty_like(ab)
    diag = np.empty(len(ab))
    banded.ldl_banded(ab, lower, diag)
    coef = np.empty_like(rhs)
    banded.solve_ldl_banded(lower, diag, rhs, coef)
    return coef, lower, diag


def _fit(u: np.ndarray, xy: np.ndarray, basis: _Basis, ell: float | None
         ) -> tuple[np.ndarray, float]:
    """Coefficients of the smoothing spline through ``(u, xy)`` and the smoothing length [m].

    ``ell`` None: the one minimising generalised cross-validation,
    ``GCV = RSS / (N - trace H)^2`` with ``trace H = trace((G + lam P)^-1 G)`` computed
    exactly from the band of the inverse (:func:`banded.trace_inverse_product`). With more
    coefficients than points (a sparse survey) both RSS and ``N - trace H`` go to zero as the
    spline interpolates, and their ratio to a finite limit that can undercut the true minimum;
    fits with more than ``MAX_DOF_FRACTION * N`` degrees of freedom are therefore not
    considered.
    """
    gram, pen, rhs = _normal_equations(u, xy, basis)
    rho = len(u) / (basis.n_cells * basis.step)
    if ell is not None:
        return _solve(gram, pen, rhs, rho * ell**4)[0], ell
    yy = float((xy**2).sum())
    n = len(u)

    def score(log_ell: float) -> float:
        coef, lower, diag = _solve(gram, pen, rhs, rho * math.exp(4.0 * log_ell))
        # RSS = |y|^2 - 2 c^T B^T y + c^T G c, with G from its band
        gc = gram[:, 0, None] * coef
        for k in range(1, 4):
            gc[:-k] += gram[:-k, k, None] * coef[k:]
            gc[k:] += gram[:-k, k, None] * coef[:-k]
        rss = max(yy - 2.0 * float((coef * rhs).sum()) + float((coef * gc).sum()), 0.0)
        dof = banded.trace_inverse_product(lower, diag, gram)
        if dof > MAX_DOF_FRACTION * n:  # GCV's 0 / 0 limit of interpolation, see above
            return math.inf
        return rss / (n - dof) ** 2

    grid = np.linspace(math.log(SMOOTHING_RANGE[0]), math.log(SMOOTHING_RANGE[1]), 25)
    scores = np.array([score(g) for g in grid])
    k = int(np.argmin(scores))  # the first finite score if every one is inf
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    best = float(minimize_scalar(score, bounds=(lo, hi), method="bounded",
                                 options={"xatol": 1e-3}).x)
    ell = math.exp(best)
    return _solve(gram, pen, rhs, rho * ell**4)[0], ell


def smooth_closed(xy: np.ndarray, ds: float, sigma: float, smoothing: float | None,
                  u: np.ndarray, period: float) -> SmoothResult:
    """Smooth points (N, 2) in driving order into a closed curve (see the module docstring).

    Args:
        xy: cleaned points [m].
        ds: knot spacing of the CHS to come [m]; the spline's knots are every ``ds / 4``.
        sigma: noise per axis (:func:`noise_sigma`) [m]; sets the foot search window.
        smoothing: smoothing length ell [m], or None to choose it by cross-validation.
        u: (N,) initial abscissae (:func:`initial_abscissae`) [m].
        period: the lap length they give [m].
    """
    n = len(xy)
    h = road_step(xy, sigma)
    window = max(3.0, 8.0 * sigma + 2.0 * h, ds)
    outliers = np.zeros(n, dtype=bool)
    ell = max(ds / 2.0, 4.0 * sigma + 1.0) if smoothing is None else smoothing
    cross_validate = False
    accepted = None
    passes = 0
    for passes in range(1, MAX_PASSES + 1):  # noqa: B007  (passes is reported)
        kept = ~outliers
        pad = min(0.5 * period, SMOOTHING_PAD)
        u_kept = np.mod(u[kept], period)
        head, tail = u_kept < pad, u_kept > period - pad
        u_fit = np.concatenate((u_kept[tail] - period, u_kept, u_kept[head] + period))
        xy_fit = np.vstack((xy[kept][tail], xy[kept], xy[kept][head]))
        span = period + 2.0 * pad
        n_cells = max(8, int(math.ceil(span / max(ds / 4.0, span / MAX_BASIS))))
        basis = _Basis(-pad, span / n_cells, n_cells)
        coef, ell_fit = _fit(u_fit, xy_fit, basis, None if cross_validate else ell)
        n_dense = int(min(max(math.ceil(period / DENSE_STEP), 64), MAX_DENSE))
        grid = np.arange(n_dense) * (period / n_dense)
        dense = _evaluate(coef, grid, basis)
        chords = np.hypot(*np.diff(np.vstack((dense, dense[:1])), axis=0).T)
        arc = np.concatenate(([0.0], np.cumsum(chords)))
        new_period = float(arc[-1])
        if accepted is not None and not (period / RUNAWAY < new_period < RUNAWAY * period):
            # the lap grew or shrank by a quarter in one pass: the spline follows noise
            # (cross-validation fooled by outliers); smooth more, no more cross-validation
            ell, cross_validate = 2.0 * max(ell, ell_fit), False
            continue
        ell = ell_fit
        centre = np.round(np.mod(u, period) / period * n_dense).astype(np.int64) % n_dense
        best = np.empty(n, dtype=np.int64)
        d2 = np.empty(n)
        half = int(math.ceil(window / period * n_dense))
        chs.nearest_in_window(dense, xy, centre, min(half, n_dense // 2), best, d2)
        dist = np.sqrt(d2)
        scale = float(np.median(dist[kept])) / 0.6745
        new_outliers = dist > max(OUTLIER_FACTOR * scale, OUTLIER_FLOOR)
        converged = (accepted is not None and abs(new_period - period) < 1e-4 * period
                     and (new_outliers == outliers).all() and not cross_validate)
        accepted = (coef, basis, grid, arc, period)
        # cross-validate on the second and third passes, once outliers are out
        cross_validate = smoothing is None and passes < 3
        u, period, outliers = arc[best], new_period, new_outliers
        if converged:
            break
    coef, basis, grid, arc, period_fit = accepted
    # equal arc-length samples of the last fit, evaluated on the spline itself
    spacing = ds / 20.0
    n_out = max(int(math.floor(arc[-1] / spacing)), 8)
    s = np.arange(n_out) * (arc[-1] / n_out)
    param = np.interp(s, arc, np.append(grid, period_fit))
    return SmoothResult(_evaluate(coef, param, basis), float(ell), outliers, passes)
