"""The CHS kernels and the spline geometry, against independent computations."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from ga_drive_env.kernels import chs
from ga_drive_env.tracks.track import Track


def hermite_plain(track: Track, s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Plain transcription of eq:CHS_1: p, dp/ds, d2p/ds2 at s in [0, L)."""
    j = int(np.searchsorted(track.s_knots, s, side="right") - 1)
    s0, s1 = track.s_knots[j], track.s_knots[j + 1]
    h = s1 - s0
    t = (s - s0) / h
    p0, p1 = track.points[j], track.points[j + 1]
    d0, d1 = h * track.tangents[j], h * track.tangents[j + 1]
    p = (2 * t**3 - 3 * t**2 + 1) * p0 + (t**3 - 2 * t**2 + t) * d0 \
        + (-2 * t**3 + 3 * t**2) * p1 + (t**3 - t**2) * d1
    dp = (6 * t**2 - 6 * t) * p0 + (3 * t**2 - 4 * t + 1) * d0 \
        + (-6 * t**2 + 6 * t) * p1 + (3 * t**2 - 2 * t) * d1
    ddp = (12 * t - 6) * p0 + (6 * t - 4) * d0 + (-12 * t + 6) * p1 + (6 * t - 2) * d1
    return p, dp / h, ddp / h**2


def chord_arc_length(track: Track, s_end: float, step: float = 0.0005) -> tuple:
    """Arc length of the spline from 0 to each sample, by summing 0.5 mm chords."""
    s = np.linspace(0.0, s_end, int(math.ceil(s_end / step)) + 1)
    p = track.position(s)
    return s, np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))))


# --- eq:CHS_1 evaluation -----------------------------------------------------------------

def test_evaluate_matches_plain_hermite_transcription(urban_lap):
    rng = np.random.default_rng(0)
    s = rng.uniform(0.0, urban_lap.length, 200)
    out = np.empty((len(s), 6))
    chs.evaluate_chs(urban_lap.s_knots, urban_lap.points, urban_lap.tangents, s, out)
    for si, row in zip(s, out, strict=True):
        p, dp, ddp = hermite_plain(urban_lap, si)
        np.testing.assert_allclose(row[:2], p, atol=1e-9)
        np.testing.assert_allclose(row[2:4], dp, atol=1e-12)
        np.testing.assert_allclose(row[4:], ddp, atol=1e-10)


def test_curve_passes_through_its_knots(urban_lap):
    np.testing.assert_allclose(urban_lap.position(urban_lap.s_knots[:-1]),
                               urban_lap.points[:-1], atol=1e-9)


def test_position_and_derivative_continuous_at_knots(urban_lap):
    eps = 1e-7
    knots = urban_lap.s_knots[1:-1]
    for s in knots:
        p_left, dp_left, _ = hermite_plain(urban_lap, s - eps)
        p_right, dp_right, _ = hermite_plain(urban_lap, s + eps)
        assert np.abs(p_left - p_right).max() < 3 * eps
        assert np.abs(dp_left - dp_right).max() < 1e-5
    # across the closing knot s = L -> 0
    np.testing.assert_allclose(urban_lap.position(urban_lap.length - 1e-7),
                               urban_lap.position(0.0), atol=1e-6)
    _, dp_end, _ = hermite_plain(urban_lap, urban_lap.length - 1e-9)
    _, dp_start, _ = hermite_plain(urban_lap, 0.0)
    np.testing.assert_allclose(dp_end, dp_start, atol=1e-6)


# --- arc length ----------------------------------------------------------------------------

def test_s_is_arc_length_on_urban_lap(urban_lap):
    s, arc = chord_arc_length(urban_lap, urban_lap.length)
    assert arc[-1] == pytest.approx(urban_lap.length, rel=1e-6)
    at_knots = np.interp(urban_lap.s_knots, s, arc)
    assert np.abs(at_knots - urban_lap.s_knots).max() < 1e-4
    # inside a segment the cubic's speed is not exactly 1: within 0.1 % of max(s, ds)
    assert (np.abs(arc - s) <= 1e-3 * np.maximum(s, 4.0)).all()


@pytest.mark.parametrize("track_name", ["circle_track", "stadium_track"])
def test_s_is_arc_length_at_knots_on_analytic_tracks(track_name, request):
    track = request.getfixturevalue(track_name)
    s, arc = chord_arc_length(track, track.length)
    at_knots = np.interp(track.s_knots[1:], s, arc)
    assert (np.abs(at_knots - track.s_knots[1:]) <= 1e-3 * track.s_knots[1:]).all()
    assert np.abs(arc - s).max() <= 1e-3 * track.length


def test_partial_arc_lengths_match_chord_sums(urban_lap):
    j = np.array([3, 40, 57, 100])
    t = np.array([1.0, 0.5, 0.25, 0.9])
    out = np.empty(len(j))
    nodes, weights = np.polynomial.legendre.leggauss(16)
    chs.partial_arc_lengths(urban_lap.s_knots, urban_lap.points, urban_lap.tangents,
                            j, t, nodes, weights, out)
    for ji, ti, length in zip(j, t, out, strict=True):
        s0 = urban_lap.s_knots[ji]
        s = np.linspace(s0, s0 + ti * (urban_lap.s_knots[ji + 1] - s0), 20001)
        p = urban_lap.position(s)
        assert length == pytest.approx(np.hypot(*np.diff(p, axis=0).T).sum(), abs=1e-7)


# --- analytic tracks -------------------------------------------------------------------------

def test_circle_has_radius_curvature_and_analytic_heading(circle_track, circle_radius):
    r = circle_radius
    assert circle_track.length == pytest.approx(2 * math.pi * r, rel=1e-3)
    s = np.linspace(0.0, circle_track.length, 5001)[:-1]
    np.testing.assert_allclose(circle_track.curvature(s), 1.0 / r, rtol=0.01)
    heading_error = np.angle(np.exp(1j * (circle_track.heading(s) - (s / r + math.pi / 2))))
    assert np.abs(heading_error).max() < 2e-3
    expected = r * np.column_stack((np.cos(s / r), np.sin(s / r)))
    assert np.hypot(*(circle_track.position(s) - expected).T).max() < 0.01


def test_heading_is_libms_atan2_and_curvature_the_cross_product_formula(urban_lap):
    # bit for bit libm's atan2 of the spline's tangent (numpy's arctan2 takes other code on
    # AVX-512 CPUs); the curvature (x' y'' - y' x'') / |r'|^3 (eq:CHS_2) computed apart
    s = np.linspace(0.0, urban_lap.length, 501)
    d = np.empty((s.size, 6))
    chs.evaluate_chs(urban_lap.s_knots, urban_lap.points, urban_lap.tangents, s, d)
    assert [float(t) for t in urban_lap.heading(s)] == [math.atan2(r[3], r[2]) for r in d]
    expected = [(r[2] * r[5] - r[3] * r[4]) / math.hypot(r[2], r[3]) ** 3 for r in d]
    np.testing.assert_allclose(urban_lap.curvature(s), expected, rtol=1e-12, atol=1e-15)


def test_stadium_curvature_zero_on_straights_and_inverse_radius_on_arcs(stadium_track,
                                                                       stadium_size):
    ls, r = stadium_size
    assert stadium_track.length == pytest.approx(2 * ls + 2 * math.pi * r, rel=1e-3)
    arc = math.pi * r
    margin = 8.0  # two knots away from the curvature steps at the joins
    straight = np.concatenate((np.linspace(margin, ls - margin, 200),
                               np.linspace(ls + arc + margin, 2 * ls + arc - margin, 200)))
    curve = np.concatenate((np.linspace(ls + margin, ls + arc - margin, 200),
                            np.linspace(2 * ls + arc + margin, 2 * ls + 2 * arc - margin, 200)))
    assert np.abs(stadium_track.curvature(straight)).max() < 0.1 / r
    np.testing.assert_allclose(stadium_track.curvature(curve), 1.0 / r, rtol=0.03)


# --- projection ------------------------------------------------------------------------------

def test_round_trip_to_frenet_to_global_under_1mm(urban_lap):
    s = np.arange(0.0, urban_lap.length, 0.2)
    for y in (-2.75, -1.75, -0.5, 0.0, 0.5, 1.75, 2.75):
        xy = urban_lap.to_global(s, np.full_like(s, y))
        s_back, y_back = urban_lap.to_frenet(xy[:, 0], xy[:, 1])
        ds = (s_back - s + 0.5 * urban_lap.length) % urban_lap.length - 0.5 * urban_lap.length
        assert np.abs(ds).max() < 1e-3
        assert np.abs(y_back - y).max() < 1e-3


def test_projection_finds_the_closest_point_by_brute_force(urban_lap):
    rng = np.random.default_rng(1)
    dense_s = np.arange(0.0, urban_lap.length, 0.005)
    dense = urban_lap.position(dense_s)
    s0 = rng.uniform(0.0, urban_lap.length, 60)
    q = urban_lap.position(s0) + rng.uniform(-2.75, 2.75, (60, 2))
    s, y = urban_lap.to_frenet(q[:, 0], q[:, 1])
    n = len(dense)
    for qi, si, yi in zip(q, s, y, strict=True):
        i = int(np.argmin(np.hypot(*(dense - qi).T)))
        best = np.inf
        for a, b in ((i - 1, i), (i, i + 1)):  # distance to the polyline's two chords
            pa, pb = dense[a % n], dense[b % n]
            f = np.clip(np.dot(qi - pa, pb - pa) / np.dot(pb - pa, pb - pa), 0.0, 1.0)
            best = min(best, float(np.hypot(*(pa + f * (pb - pa) - qi))))
        assert abs(yi) == pytest.approx(best, abs=2e-6)
        ds = abs(dense_s[i] - si)
        assert min(ds, urban_lap.length - ds) < 0.01


def test_lateral_offset_is_positive_to_the_left(circle_track, circle_radius):
    # counter-clockwise circle: the centre is on the left
    s, y = circle_track.to_frenet(np.array([circle_radius - 1.0, circle_radius + 1.0]),
                                  np.zeros(2))
    assert y[0] == pytest.approx(1.0, abs=0.01)
    assert y[1] == pytest.approx(-1.0, abs=0.01)


# --- table and wrap ------------------------------------------------------------------------

def test_table_lookup_agrees_with_exact_spline(urban_lap):
    table = urban_lap.table()
    rng = np.random.default_rng(2)
    s = rng.uniform(-urban_lap.length, 2 * urban_lap.length, 2000)
    looked_up = np.array([chs.heading_curvature(table, si) for si in s])
    theta_err = np.angle(np.exp(1j * (looked_up[:, 0] - urban_lap.heading(s))))
    sw = np.mod(s, urban_lap.length)
    gap = np.abs(sw[:, None] - urban_lap.s_knots[None, :]).min(axis=1)
    smooth = gap > 2 * table.ds  # a C1 spline's curvature jumps at knots
    # linear interpolation: error <= kappa_max ds^2 / 8 where smooth, ~jump * ds / 4 at knots
    assert np.abs(theta_err[smooth]).max() < 1e-4
    assert np.abs(theta_err).max() < 1e-3
    np.testing.assert_allclose(looked_up[smooth, 1], urban_lap.curvature(s[smooth]),
                               atol=2e-4)


def test_table_is_unwrapped_closed_and_cached(urban_lap):
    table = urban_lap.table(0.05)
    assert table.ds <= 0.05
    assert table.theta[-1] == pytest.approx(table.theta[0] + 2 * math.pi, abs=1e-12)
    assert table.kappa[-1] == table.kappa[0]
    assert np.abs(np.diff(table.theta)).max() < 0.05 * 0.25  # unwrapped: no 2 pi jumps
    assert urban_lap.table(0.05) is table
    assert not table.theta.flags.writeable


def test_wrap_s_maps_onto_half_open_lap():
    assert chs.wrap_s(450.0, 450.0) == 0.0
    assert chs.wrap_s(-1e-18, 450.0) == 0.0
    assert chs.wrap_s(-1.0, 450.0) == pytest.approx(449.0)
    assert chs.wrap_s(901.5, 450.0) == pytest.approx(1.5)


LAP_END_ABSCISSAE = (0.0, -1e-12, 1.0, -1.0, 1e-12)
"""Offsets [m] from 0, L and 3 L where a cell look-up can run off the end of its arrays."""


def test_table_cell_stays_in_the_table_and_rebuilds_the_abscissa(urban_lap):
    table = urban_lap.table()
    n, length = table.theta.shape[0], table.length
    for base in (0.0, length, 3 * length, -length):
        for s in (base + d for d in LAP_END_ABSCISSAE):
            i, f = chs.table_cell(table, s)
            assert 0 <= i <= n - 2 and 0.0 <= f <= 1.0 + 1e-9
            assert (i + f) * table.ds == pytest.approx(chs.wrap_s(s, length), abs=1e-6)


def test_segment_parameter_rebuilds_the_abscissa(urban_lap):
    s_knots, length = urban_lap.s_knots, urban_lap.length
    s = np.concatenate(([base + d for base in (0.0, length, -length) for d in LAP_END_ABSCISSAE],
                        s_knots, np.random.default_rng(5).uniform(-length, 2 * length, 200)))
    for si in s:
        j, t = chs.segment_parameter(s_knots, length, si)
        assert 0 <= j < urban_lap.n_knots and 0.0 <= t < 1.0
        assert s_knots[j] + t * (s_knots[j + 1] - s_knots[j]) == pytest.approx(
            chs.wrap_s(si, length), abs=1e-9)


# --- linear algebra --------------------------------------------------------------------------

def test_cyclic_tridiagonal_solver_matches_dense_solve():
    rng = np.random.default_rng(3)
    n = 9
    off = rng.uniform(-1.0, 1.0, n)
    diag = 2.5 + rng.uniform(0.0, 1.0, n)
    dense = np.diag(diag)
    for j in range(n):
        dense[j, (j + 1) % n] = dense[(j + 1) % n, j] = off[j]
    rhs = rng.normal(size=(n, 2))
    out = np.empty_like(rhs)
    chs.solve_cyclic_tridiagonal(diag, off, rhs, out)
    np.testing.assert_allclose(out, np.linalg.solve(dense, rhs), atol=1e-12)


def test_tangent_fit_solves_eq_res_1_least_squares(stadium_track):
    """The normal equations give the dense least-squares solution of eq:res_1."""
    track = stadium_track
    rng = np.random.default_rng(4)
    s_knots, points = track.s_knots, track.points
    u = rng.uniform(0.0, track.length, 800)
    xy = track.position(u) + rng.normal(0.0, 0.01, (800, 2))
    n = track.n_knots
    diag, off, rhs = np.zeros(n), np.zeros(n), np.zeros((n, 2))
    chs.tangent_normal_equations(s_knots, points, u, xy, diag, off, rhs)
    m = np.empty((n, 2))
    chs.solve_cyclic_tridiagonal(diag, off, rhs, m)
    design = np.zeros((len(u), n))  # independent: explicit design matrix of eq:CHS_1
    target = xy.copy()
    j = np.searchsorted(s_knots, u, side="right") - 1
    h = np.diff(s_knots)[j]
    t = (u - s_knots[j]) / h
    rows = np.arange(len(u))
    design[rows, j] += h * (t**3 - 2 * t**2 + t)
    design[rows, (j + 1) % n] += h * (t**3 - t**2)
    target -= (2 * t**3 - 3 * t**2 + 1)[:, None] * points[j]
    target -= (-2 * t**3 + 3 * t**2)[:, None] * points[j + 1]
    expected = np.linalg.lstsq(design, target, rcond=None)[0]
    np.testing.assert_allclose(m, expected, atol=1e-8)


# --- numba debuggability ---------------------------------------------------------------------

_NO_JIT_SCRIPT = """
import json, numpy as np
from ga_drive_env.tracks.track import Track
a = np.linspace(0, 2 * np.pi, 120, endpoint=False)
track = Track.from_points(12.0 * np.column_stack((np.cos(a), np.sin(a))))
s, y = track.to_frenet(np.array([10.0, -3.0]), np.array([2.0, 11.5]))
print(json.dumps({"s_knots": track.s_knots.tolist(), "tangents": track.tangents.tolist(),
                  "s": s.tolist(), "y": y.tolist()}))
"""


def test_kernels_give_the_same_answers_without_jit():
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    run = subprocess.run([sys.executable, "-c", _NO_JIT_SCRIPT], env=env, check=True,
                         capture_output=True, text=True, timeout=120)
    pure = json.loads(run.stdout)
    a = np.linspace(0, 2 * np.pi, 120, endpoint=False)
    track = Track.from_points(12.0 * np.column_stack((np.cos(a), np.sin(a))))
    s, y = track.to_frenet(np.array([10.0, -3.0]), np.array([2.0, 11.5]))
    np.testing.assert_allclose(pure["s_knots"], track.s_knots, atol=1e-9)
    np.testing.assert_allclose(pure["tangents"], track.tangents, atol=1e-9)
    np.testing.assert_allclose(pure["s"], s, atol=1e-9)
    np.testing.assert_allclose(pure["y"], y, atol=1e-9)
