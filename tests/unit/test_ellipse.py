"""Ellipse gaps against dense boundary sampling (plain numpy) and analytic cases."""

from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np
import pytest

from ga_drive_env.kernels.ellipse import ellipse_gap, ellipse_gap_approx, obstacle_gaps
from ga_drive_env.kernels.obstacles import IO_A, IO_B, IO_S, IO_THETA, IO_Y, NO

EGO_A, EGO_B = 2.0, 0.95
OBS_A, OBS_B = 2.0, 1.0
N_COARSE = 600
"""Boundary samples per ellipse in the reference's brute-force stage."""


def boundary(cx, cy, th, a, b, u):
    """Points of the ellipse boundary at parameters ``u`` [rad], shape (len(u),) each."""
    x = a * np.cos(u)
    y = b * np.sin(u)
    return cx + x * math.cos(th) - y * math.sin(th), cy + x * math.sin(th) + y * math.cos(th)


def implicit(cx, cy, th, a, b, x, y):
    """(x'/a)^2 + (y'/b)^2 in the ellipse's axes: < 1 inside, > 1 outside."""
    dx, dy = x - cx, y - cy
    lx = dx * math.cos(th) + dy * math.sin(th)
    ly = -dx * math.sin(th) + dy * math.cos(th)
    return (lx / a) ** 2 + (ly / b) ** 2


def min_pair_distance(x1, y1, x2, y2):
    d2 = (x1[:, None] - x2[None, :]) ** 2 + (y1[:, None] - y2[None, :]) ** 2
    i, j = np.unravel_index(np.argmin(d2), d2.shape)
    return math.sqrt(d2[i, j]), i, j


def reference_closest_pair(e1, e2):
    """Minimum distance between two boundaries by brute force over sampled points.

    Stage 1: all pairs of N_COARSE points per boundary. Stage 2: all pairs of N_COARSE points
    in windows of +-4 coarse steps around the best pair, a parameter step of 8 * 2 pi / 600^2
    ~ 1.4e-4 rad (as fine as ~45 000 points per boundary). Every sampled distance joins two
    true boundary points, so the result is an upper bound of the gap.
    """
    u = np.linspace(0.0, 2.0 * np.pi, N_COARSE, endpoint=False)
    x1, y1 = boundary(*e1, u)
    x2, y2 = boundary(*e2, u)
    _, i, j = min_pair_distance(x1, y1, x2, y2)
    step = 2.0 * np.pi / N_COARSE
    w = np.linspace(-4.0 * step, 4.0 * step + 1e-12, N_COARSE)  # includes the coarse pair
    fx1, fy1 = boundary(*e1, u[i] + w)
    fx2, fy2 = boundary(*e2, u[j] + w)
    fine, k, m = min_pair_distance(fx1, fy1, fx2, fy2)
    return fine, np.array([fx1[k], fy1[k]]), np.array([fx2[m], fy2[m]])


def reference_gap(e1, e2):
    return reference_closest_pair(e1, e2)[0]


def random_ellipse(rng, max_aspect=8.0):
    a = rng.uniform(0.3, 3.0)
    b = a / rng.uniform(1.0, max_aspect)
    if rng.random() < 0.5:
        a, b = b, a
    return a, b


def random_disjoint_poses(rng, n):
    """``n`` pairs of ellipses whose boundaries are >= 2 cm apart and neither contains the other.

    Disjointness is checked independently of the code under test: the sampled boundaries do
    not come within 2 cm, and neither centre lies inside the other ellipse.
    """
    poses = []
    while len(poses) < n:
        a1, b1 = random_ellipse(rng)
        a2, b2 = random_ellipse(rng)
        th1, th2 = rng.uniform(-math.pi, math.pi, 2)
        r = rng.uniform(0.2, 1.3) * (max(a1, b1) + max(a2, b2))
        beta = rng.uniform(-math.pi, math.pi)
        cx1, cy1 = rng.uniform(-5.0, 5.0, 2)
        e1 = (cx1, cy1, th1, a1, b1)
        e2 = (cx1 + r * math.cos(beta), cy1 + r * math.sin(beta), th2, a2, b2)
        if implicit(*e1, e2[0], e2[1]) <= 1.0 or implicit(*e2, e1[0], e1[1]) <= 1.0:
            continue
        ref = reference_gap(e1, e2)
        if ref > 0.02:
            poses.append((e1, e2, ref))
    return poses


@pytest.fixture(scope="module")
def disjoint_poses():
    return random_disjoint_poses(np.random.default_rng(20240601), 200)


def test_accurate_gap_matches_dense_sampling(disjoint_poses):
    """200 random disjoint pairs (gaps 3 cm to 4 m), aspect ratios up to 8: |error| < 1 cm.

    Measured: largest |error| 1e-7 m, the reference's own resolution.
    """
    errors = np.array([ellipse_gap(*e1, *e2) - ref for e1, e2, ref in disjoint_poses])
    assert np.abs(errors).max() < 0.01
    # the reference is an upper bound of the gap, resolved to well under a millimetre
    assert errors.max() < 1e-9
    assert np.abs(errors).max() < 1e-3


def test_accurate_gap_near_contact(disjoint_poses):
    """Slide ellipse 2 along the closest-point direction to leave gaps of 1 to 5 mm: between
    convex sets that translation reduces the gap by exactly its length."""
    rng = np.random.default_rng(8)
    for e1, e2, _ in disjoint_poses[:40]:
        gap, p, q = reference_closest_pair(e1, e2)
        n = (q - p) / gap
        shift = gap - rng.uniform(0.001, 0.005)
        moved = (e2[0] - shift * n[0], e2[1] - shift * n[1], *e2[2:])
        assert ellipse_gap(*e1, *moved) == pytest.approx(gap - shift, abs=1e-6)


def test_accurate_gap_is_symmetric(disjoint_poses):
    rng = np.random.default_rng(7)
    pairs = [(e1, e2) for e1, e2, _ in disjoint_poses[:50]]
    for _ in range(50):  # overlapping pairs too
        e1 = (*rng.uniform(-1, 1, 2), rng.uniform(-4, 4), *random_ellipse(rng))
        e2 = (*rng.uniform(-1, 1, 2), rng.uniform(-4, 4), *random_ellipse(rng))
        pairs.append((e1, e2))
    for e1, e2 in pairs:
        assert ellipse_gap(*e1, *e2) == pytest.approx(ellipse_gap(*e2, *e1), abs=1e-9)


def test_accurate_gap_is_exact_for_circles():
    rng = np.random.default_rng(3)
    for _ in range(200):  # disjoint, intersecting and nested circles
        c1, c2 = rng.uniform(-4.0, 4.0, (2, 2))
        r1, r2 = rng.uniform(0.1, 3.0, 2)
        expected = math.hypot(*(c2 - c1)) - r1 - r2
        gap = ellipse_gap(c1[0], c1[1], rng.uniform(-3, 3), r1, r1,
                          c2[0], c2[1], rng.uniform(-3, 3), r2, r2)
        assert gap == pytest.approx(expected, abs=1e-9)


@pytest.mark.parametrize("d", [0.0, 0.7, 1.9, 2.5, 4.0, 7.3])
def test_side_by_side_aligned_gap_is_d_minus_semi_minors(d):
    """Both headings 0, centres on the y axis: gap d - b1 - b2 (minus the depth when < 0)."""
    assert ellipse_gap(0, 0, 0, EGO_A, EGO_B, 0, d, 0, OBS_A, OBS_B) == pytest.approx(
        d - EGO_B - OBS_B, abs=1e-9)


@pytest.mark.parametrize("d", [3.5, 3.9, 4.0, 4.3, 6.0, 12.0])
def test_head_on_aligned_gap_is_d_minus_semi_majors(d):
    """Centres on the shared major axis: gap d - a1 - a2, also for overlaps shallower than
    the Minkowski sum's tip radius of curvature b1^2/a1 + b2^2/a2 (~0.95 m)."""
    assert ellipse_gap(1, 2, 0.3, EGO_A, EGO_B, 1 + d * math.cos(0.3), 2 + d * math.sin(0.3),
                       0.3, OBS_A, OBS_B) == pytest.approx(d - EGO_A - OBS_A, abs=1e-9)


def test_intersecting_ellipses_have_negative_gap():
    """Pairs where a boundary point of one lies inside the other (checked by the implicit
    equation on sampled points) give a negative gap."""
    rng = np.random.default_rng(11)
    u = np.linspace(0.0, 2.0 * np.pi, 400, endpoint=False)
    n_checked = 0
    while n_checked < 100:
        e1 = (0.0, 0.0, rng.uniform(-3, 3), *random_ellipse(rng))
        e2 = (*rng.uniform(-3, 3, 2), rng.uniform(-3, 3), *random_ellipse(rng))
        inside = implicit(*e2, *boundary(*e1, u)) < 0.98
        if inside.any() and not inside.all():
            assert ellipse_gap(*e1, *e2) < 0.0
            assert ellipse_gap(*e2, *e1) < 0.0
            n_checked += 1


def test_nested_ellipses_have_negative_gap():
    rng = np.random.default_rng(12)
    u = np.linspace(0.0, 2.0 * np.pi, 400, endpoint=False)
    n_checked = 0
    while n_checked < 50:
        big = (0.0, 0.0, rng.uniform(-3, 3), rng.uniform(2.0, 4.0), rng.uniform(1.5, 3.0))
        small = (*rng.uniform(-1, 1, 2), rng.uniform(-3, 3), rng.uniform(0.1, 1.0),
                 rng.uniform(0.1, 1.0))
        if (implicit(*big, *boundary(*small, u)) < 1.0).all():
            assert ellipse_gap(*big, *small) < 0.0
            assert ellipse_gap(*small, *big) < 0.0
            n_checked += 1


def test_deeper_overlap_is_more_negative():
    """Sliding an obstacle into the ego along a skewed line: the gap decreases strictly."""
    ts = np.linspace(6.0, 0.0, 61)
    gaps = [ellipse_gap(0, 0, 0.2, EGO_A, EGO_B, t * 0.8, t * 0.6, -0.4, OBS_A, OBS_B)
            for t in ts]
    assert gaps[0] > 0.0 > gaps[-1]
    assert np.all(np.diff(gaps) < 0.0)


# --- the paper's five-line approximation ---------------------------------------------------


@pytest.mark.parametrize("d", [4.1, 5.0, 9.0, 15.0])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_approx_head_on_is_exact(d, sign):
    """Aligned on one axis (ahead and behind): d - a1 - a2 exactly."""
    th = 0.4
    gap = ellipse_gap_approx(0, 0, th, EGO_A, EGO_B, sign * d * math.cos(th),
                             sign * d * math.sin(th), th, OBS_A, OBS_B)
    assert gap == pytest.approx(d - EGO_A - OBS_A, abs=1e-12)


@pytest.mark.parametrize("d", [2.0, 3.0, 6.0])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_approx_side_by_side_is_exact(d, sign):
    """Both headings 0, centres on the y axis (left and right): d - b1 - b2 exactly."""
    gap = ellipse_gap_approx(0, 0, 0, EGO_A, EGO_B, 0, sign * d, 0, OBS_A, OBS_B)
    assert gap == pytest.approx(d - EGO_B - OBS_B, abs=1e-12)


def reference_approx(e1, e2):
    """Independent transcription of the five-line rule in world coordinates.

    Lines ``c1 + o n + t e`` for ``o = k w / 3``, ``k = -2..2``, ``w`` the ego support
    half-width across the centre line; intersections from ``(p - c)^T M (p - c) = 1`` with
    ``M = R diag(a^-2, b^-2) R^T`` by ``np.roots``.
    """
    c1, c2 = np.array(e1[:2]), np.array(e2[:2])
    e = (c2 - c1) / np.linalg.norm(c2 - c1)
    n = np.array([-e[1], e[0]])
    u1 = np.array([math.cos(e1[2]), math.sin(e1[2])])
    v1 = np.array([-u1[1], u1[0]])
    w = math.sqrt((e1[3] * (n @ u1)) ** 2 + (e1[4] * (n @ v1)) ** 2)

    def chord(ell, origin):
        c, th, a, b = np.array(ell[:2]), ell[2], ell[3], ell[4]
        rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
        m = rot @ np.diag([a**-2, b**-2]) @ rot.T
        r = origin - c
        roots = np.roots([e @ m @ e, 2 * (r @ m @ e), r @ m @ r - 1])
        return None if np.iscomplex(roots).any() else np.sort(roots.real)

    gaps = []
    for k in (-2, -1, 0, 1, 2):
        origin = c1 + k * w / 3 * n
        ch1, ch2 = chord(e1, origin), chord(e2, origin)
        if ch2 is None:
            continue
        (i1, o1), (i2, o2) = ch1, ch2
        if i2 >= o1:
            gaps.append(i2 - o1)
        elif i1 >= o2:
            gaps.append(i1 - o2)
        else:
            gaps.append(-(min(o1, o2) - max(i1, i2)))
    return min(gaps)


def test_approx_matches_independent_transcription():
    rng = np.random.default_rng(4)
    for _ in range(300):
        e1 = (*rng.uniform(-2, 2, 2), rng.uniform(-4, 4), *random_ellipse(rng, 4.0))
        e2 = (*rng.uniform(-6, 6, 2), rng.uniform(-4, 4), *random_ellipse(rng, 4.0))
        assert ellipse_gap_approx(*e1, *e2) == pytest.approx(reference_approx(e1, e2),
                                                             abs=1e-9)


def implicit_chord_start(ell, y):
    """Smallest x where the horizontal line at ``y`` enters the ellipse (1e-4 m sampling)."""
    x = np.linspace(-10.0, 10.0, 200_001)
    return x[implicit(*ell, x, np.full_like(x, y)) <= 1.0].min()


def test_approx_uses_the_offset_lines():
    """A thin bar crossing ahead of an axis-aligned ego obliquely (heading 0.5 rad) is
    nearest on the line y = -2 b1 / 3: gap = bar entry - ego front on each line."""
    e1 = (0.0, 0.0, 0.0, EGO_A, EGO_B)
    e2 = (4.5, 0.0, 0.5, 3.0, 0.1)
    line_gaps = [implicit_chord_start(e2, k * EGO_B / 3) - EGO_A * math.sqrt(1 - (k / 3) ** 2)
                 for k in (-2, -1, 0, 1, 2)]
    assert np.argmin(line_gaps) == 0
    assert ellipse_gap_approx(*e1, *e2) == pytest.approx(min(line_gaps), abs=2e-4)
    assert ellipse_gap_approx(*e1, *e2) == pytest.approx(reference_approx(e1, e2), abs=1e-9)


def test_approx_overlap_along_the_centre_line():
    """Head-on overlap of depth 0.5 m: the chords on the centre line overlap by 0.5 m."""
    gap = ellipse_gap_approx(0, 0, 0, EGO_A, EGO_B, 3.5, 0, 0, OBS_A, OBS_B)
    assert gap == pytest.approx(-0.5, abs=1e-12)


def test_approx_for_coincident_centres_is_minus_the_shorter_chord():
    gap = ellipse_gap_approx(0, 0, 0, EGO_A, EGO_B, 0, 0, math.pi / 2, OBS_A, OBS_B)
    assert gap == pytest.approx(-2.0 * OBS_B, abs=1e-12)  # ego heading = centre line


def driving_poses(rng, n):
    """Ego 2.0 x 0.95 and obstacle 2 x 1, headings within +-30 deg of the road, centres
    0.5-15 m apart in any direction."""
    half = math.radians(30.0)
    th1 = rng.uniform(-half, half, n)
    th2 = rng.uniform(-half, half, n)
    r = rng.uniform(0.5, 15.0, n)
    beta = rng.uniform(-math.pi, math.pi, n)
    return th1, r * np.cos(beta), r * np.sin(beta), th2


def test_approx_error_on_driving_poses_is_measured_and_bounded():
    """Five-line gap minus accurate gap over 4000 driving poses (seed 5).

    Measured (this seed): over the 3410 disjoint poses the approximation over-estimates by
    0.18 m on average and 0.56 m at most (median 0.14 m, 99th percentile 0.53 m; median
    relative error 3 %); over the 317 with a true gap below 1 m, by 0.055 m on average and
    0.19 m at most. It never under-estimates a positive gap (every positive line gap joins
    two boundary points). The worst cases are far obstacles on a diagonal bearing, whose
    closest points lie outside the band the five lines cover. Of the 590 overlapping poses
    one is missed (approximation +9 mm for a true overlap of 0.3 mm). Over 20 000 poses of
    another seed: mean 0.19 m, max 0.57 m; 22 of 3179 overlaps missed, by at most 4 cm.
    """
    th1, x2, y2, th2 = driving_poses(np.random.default_rng(5), 4000)
    exact = np.array([ellipse_gap(0, 0, a, EGO_A, EGO_B, x, y, b, OBS_A, OBS_B)
                      for a, x, y, b in zip(th1, x2, y2, th2, strict=True)])
    approx = np.array([ellipse_gap_approx(0, 0, a, EGO_A, EGO_B, x, y, b, OBS_A, OBS_B)
                       for a, x, y, b in zip(th1, x2, y2, th2, strict=True)])
    disjoint = exact > 0.0
    err = approx[disjoint] - exact[disjoint]
    near = exact[disjoint] < 1.0
    assert disjoint.sum() > 3000
    assert err.min() > -1e-9  # never under-estimates a positive gap
    assert err.mean() < 0.25
    assert err.max() < 0.65
    assert err[near].mean() < 0.08
    assert err[near].max() < 0.25
    # a negative approximation is a chord overlap, hence a true overlap
    assert np.all(exact[approx < 0.0] < 0.0)
    missed = (~disjoint) & (approx > 0.0)
    assert missed.sum() < 0.02 * (~disjoint).sum()
    assert np.all(approx[missed] < 0.1)
    assert np.all(exact[missed] > -0.1)


def test_positive_approx_never_underestimates_random_poses(disjoint_poses):
    for e1, e2, _ in disjoint_poses:
        approx = ellipse_gap_approx(*e1, *e2)
        if approx > 0.0:
            assert approx >= ellipse_gap(*e1, *e2) - 1e-9


# --- batch kernel ----------------------------------------------------------------------------


@pytest.mark.parametrize("approx", [False, True])
def test_obstacle_gaps_matches_pairwise_calls(approx):
    rng = np.random.default_rng(9)
    obstacles = np.zeros((6, NO))
    obstacles[:, IO_S] = rng.uniform(-10, 10, 6)
    obstacles[:, IO_Y] = rng.uniform(-3, 3, 6)
    obstacles[:, IO_THETA] = rng.uniform(-1, 1, 6)
    obstacles[:, IO_A] = rng.uniform(1, 3, 6)
    obstacles[:, IO_B] = rng.uniform(0.5, 1, 6)
    out = np.full(6, np.nan)
    obstacle_gaps(0.5, -0.2, 0.1, EGO_A, EGO_B, obstacles, approx, out)
    fn = ellipse_gap_approx if approx else ellipse_gap
    for k, row in enumerate(obstacles):
        assert out[k] == fn(0.5, -0.2, 0.1, EGO_A, EGO_B, row[IO_S], row[IO_Y], row[IO_THETA],
                            row[IO_A], row[IO_B])
    obstacle_gaps(0.0, 0.0, 0.0, EGO_A, EGO_B, np.zeros((0, NO)), approx, np.zeros(0))


SCRIPT = """
from ga_drive_env.kernels.ellipse import ellipse_gap, ellipse_gap_approx
print(repr(ellipse_gap(0.1, 0.2, 0.3, 2.0, 0.95, 3.0, 2.0, -0.5, 2.0, 1.0)))
print(repr(ellipse_gap_approx(0.1, 0.2, 0.3, 2.0, 0.95, 3.0, 2.0, -0.5, 2.0, 1.0)))
"""


def test_kernels_run_without_jit():
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    res = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True,
                         text=True, check=True, timeout=120)
    gap, approx = (float(v) for v in res.stdout.split())
    assert gap == pytest.approx(ellipse_gap(0.1, 0.2, 0.3, 2.0, 0.95, 3.0, 2.0, -0.5, 2.0, 1.0),
                                abs=1e-12)
    assert approx == pytest.approx(
        ellipse_gap_approx(0.1, 0.2, 0.3, 2.0, 0.95, 3.0, 2.0, -0.5, 2.0, 1.0), abs=1e-12)
