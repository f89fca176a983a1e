"""Clean polylines with corners: rounded to a drivable radius before the fit (issue #25).

The street circuit is drawn by hand: a 3.2 km loop of straights with 90-degree corners (four
sharp, one already rounded to 15 m and one to 3 m) and two 120-degree corners, resampled
every 0.5 m without noise, as a published centreline or an OSM way is.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ga_drive_env.tracks import corners
from ga_drive_env.tracks.quality import QualityGate
from ga_drive_env.tracks.track import Track

VERTICES = 1.5 * np.array([(0, 0), (600, 0), (600, 250), (350, 250), (350, 400), (150, 400),
                           (250, 227), (0, 227)], dtype=float)
RADII = (0.0, 0.0, 15.0, 0.0, 3.0, 0.0, 0.0, 0.0)
"""Corner radius of the circuit at each vertex [m]; 0 a sharp corner."""


def polyline(vertices: np.ndarray, radii: tuple[float, ...]) -> np.ndarray:
    """Closed polyline through ``vertices``, a corner with a radius as an arc (0.1 m steps)."""
    out = []
    for k, (p, r) in enumerate(zip(vertices, radii, strict=True)):
        if r == 0.0:
            out.append(p)
            continue
        u_in = (p - vertices[k - 1]) / math.dist(p, vertices[k - 1])
        nxt = vertices[(k + 1) % len(vertices)]
        u_out = (nxt - p) / math.dist(nxt, p)
        turn = math.atan2(u_in[0] * u_out[1] - u_in[1] * u_out[0], u_in @ u_out)
        normal = math.copysign(1.0, turn) * np.array([-u_in[1], u_in[0]])
        centre = p - r * math.tan(abs(turn) / 2) * u_in + r * normal
        start = math.atan2(*(-normal)[::-1])
        for a in start + np.linspace(0.0, turn, int(abs(turn) * r / 0.1) + 2):
            out.append(centre + r * np.array([math.cos(a), math.sin(a)]))
    return np.array(out)


def resample(closed_polyline: np.ndarray, spacing: float) -> tuple[np.ndarray, float]:
    """Points every ``spacing`` along a closed polyline, and its length [m]."""
    closed = np.vstack((closed_polyline, closed_polyline[:1]))
    arc = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(closed, axis=0).T))))
    s = np.arange(0.0, arc[-1], spacing)
    return np.column_stack((np.interp(s, arc, closed[:, 0]),
                            np.interp(s, arc, closed[:, 1]))), float(arc[-1])


CIRCUIT, CIRCUIT_LENGTH = resample(polyline(VERTICES, RADII), 0.5)
SMALL_CIRCUIT = resample(polyline(VERTICES / 3.0, RADII), 0.5)[0]
"""The circuit at a third of its size (1 km), for the tests that need any such polyline."""


@pytest.fixture(scope="module")
def circuit() -> Track:
    return Track.from_points(CIRCUIT)


def test_clean_street_circuit_is_refused_without_rounding():
    with pytest.raises(ValueError, match=r"a turn of radius 0\.\d+ m .* min_radius"):
        Track.from_points(SMALL_CIRCUIT, min_radius=0.0)


def test_clean_street_circuit_fits_with_its_corners_rounded(circuit):
    assert abs(circuit.length / CIRCUIT_LENGTH - 1.0) < 0.01  # measured -0.77 %
    # away from the rounded corners the centreline follows the polyline
    kept = corners.round_corners(CIRCUIT, corners.DEFAULT_MIN_RADIUS).source
    kept = kept[kept >= 0]
    assert 0.9 * len(CIRCUIT) < len(kept) < len(CIRCUIT)
    _, y = circuit.to_frenet(CIRCUIT[kept, 0], CIRCUIT[kept, 1])
    assert np.abs(y).max() <= 0.5  # measured 0.006 m
    # every point counts in the residual, the corners' too
    report = circuit.fit_report
    assert report.n_used == len(CIRCUIT)
    assert report.max_residual == pytest.approx(max(c.displacement for c in report.corners),
                                                abs=0.05)


def test_the_report_lists_each_rounded_corner(circuit):
    rounded = circuit.fit_report.corners
    sharp = [k for k, r in enumerate(RADII) if r < corners.DEFAULT_MIN_RADIUS]
    assert len(rounded) == len(sharp)  # the 15 m corner is left as it is
    assert [c.s for c in rounded] == sorted(c.s for c in rounded)
    for c in rounded:
        vertex = VERTICES[np.argmin(np.hypot(*(VERTICES - (c.x, c.y)).T))]
        assert math.dist(vertex, (c.x, c.y)) < 2.0  # the point moved most is the corner's
        assert c.radius == corners.DEFAULT_MIN_RADIUS
        assert c.original_radius < 3.5
        assert 0.85 * c.radius < c.fitted_radius < 1.05 * c.radius  # measured 4.45-4.85 m
        np.testing.assert_allclose(circuit.position(c.s), (c.x, c.y), atol=c.displacement + 0.1)
    turns = sorted(c.turn_deg for c in rounded)
    np.testing.assert_allclose(turns, [-120, -90, 90, 90, 90, 90, 120], atol=0.1)
    assert f"{len(rounded)} corners rounded to 5 m" in circuit.fit_report.summary()
    assert circuit.smallest_radius()[0] > 4.3  # measured 4.45 m


def test_a_road_without_tight_corners_is_fitted_as_before():
    a = np.linspace(0.0, 2 * np.pi, 1500, endpoint=False)
    xy = np.column_stack((120 * np.cos(a) + 10 * np.cos(3 * a), 80 * np.sin(a)))
    default, unrounded = Track.from_points(xy), Track.from_points(xy, min_radius=0.0)
    assert default.fit_report.corners == ()
    for name in ("s_knots", "points", "tangents"):
        np.testing.assert_array_equal(getattr(default, name), getattr(unrounded, name))


def test_noisy_points_are_smoothed_then_the_smoothed_curve_is_rounded(circuit):
    noisy = CIRCUIT + np.random.default_rng(3).normal(0.0, 0.05, CIRCUIT.shape)
    lifted = QualityGate(check_turn_radius=False, allow_overlap=True)
    smoothed_only = Track.from_points(noisy, min_radius=0.0, gate=lifted)
    assert smoothed_only.smallest_radius()[0] < 2.0  # measured 1.14 m: too tight
    track = Track.from_points(noisy)
    assert track.fit_report.method == "smoothed"
    assert len(track.fit_report.corners) == len(circuit.fit_report.corners)
    assert abs(track.length / CIRCUIT_LENGTH - 1.0) < 0.01
    assert track.smallest_radius()[0] > 4.0  # measured 4.48 m


def test_a_larger_min_radius_moves_the_corners_more(circuit):
    wide = Track.from_points(CIRCUIT, min_radius=10.0)
    assert all(c.radius == 10.0 for c in wide.fit_report.corners)
    assert len(wide.fit_report.corners) == len(circuit.fit_report.corners)
    assert max(c.displacement for c in wide.fit_report.corners) > max(
        c.displacement for c in circuit.fit_report.corners)
    assert wide.smallest_radius()[0] > 8.0  # measured 8.48 m


def test_corners_that_cannot_be_rounded_name_where_and_the_option():
    spike = resample(np.array([(0, 0), (300, 0), (300, 100), (200, 100), (260, 101),
                               (0, 100)], dtype=float), 0.5)[0]
    with pytest.raises(ValueError, match=r"corner at \(.*\) turns by .* degrees.*min_radius=0"):
        Track.from_points(spike)
    step = resample(np.array([(0, 0), (300, 0), (300, 100), (150, 100), (150, 110),
                              (0, 110)], dtype=float), 0.5)[0]
    with pytest.raises(ValueError, match=r"corners at \(.*\) and \(.*\) are too close .* "
                                         r"min_radius = 5 m"):
        Track.from_points(step)
    Track.from_points(step, min_radius=2.0, road_width=3.0, bound_low=-0.5, bound_high=0.5)


def test_min_radius_is_validated():
    with pytest.raises(ValueError, match="min_radius must be a length >= 0"):
        Track.from_points(SMALL_CIRCUIT, min_radius=-1.0)


def test_ga_drive_track_lists_the_rounded_corners(tmp_path, capsys):
    from planners.cli.track import main

    path = tmp_path / "circuit.csv"
    np.savetxt(path, SMALL_CIRCUIT, delimiter=",", header="x,y", comments="")
    assert main([str(path), "--png", str(tmp_path / "c.png"), "--min-radius", "8"]) == 0
    out = capsys.readouterr().out
    assert "7 corners rounded to 8 m" in out
    assert out.count("rounded to 8 m (fitted ") == 7
    assert main([str(path), "--png", str(tmp_path / "c.png"), "--min-radius", "0"]) == 2
    assert "min_radius" in capsys.readouterr().err
