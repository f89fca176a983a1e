"""Track: validation, queries, constructors, CSV I/O, and the shipped urban lap."""

from __future__ import annotations

import dataclasses
import math
import pickle

import numpy as np
import pytest

from ga_drive_env.kernels import chs
from ga_drive_env.kernels.chs import wrap_angle
from ga_drive_env.tracks.track import URBAN_LAP_KNOTS_CSV, Track, load_track
from ga_drive_env.tracks.urban_lap import URBAN_LAP_DESIGN, synthesise_survey, urban_lap_centreline


def knot_arrays(track: Track) -> dict:
    return {"s_knots": np.array(track.s_knots), "points": np.array(track.points),
            "tangents": np.array(track.tangents)}


def polyline_distances(curve: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Distance of each point q (M, 2) to a closed polyline (n, 2) of 5 mm chords.

    Nearest vertex by a coarse-to-fine search (2 m, 5 cm), then the exact distance to the
    chords within 10 cm of it: independent of the projection kernel.
    """
    n = len(curve)
    coarse = np.argmin(((q[:, None] - curve[None, ::400]) ** 2).sum(axis=2), axis=1) * 400
    medium = (coarse[:, None] + np.arange(-400, 401, 10)[None, :]) % n
    best = medium[np.arange(len(q)), np.argmin(((q[:, None] - curve[medium]) ** 2).sum(axis=2),
                                               axis=1)]
    window = (best[:, None] + np.arange(-20, 21)[None, :]) % n
    a, b = curve[window], curve[(window + 1) % n]
    ab = b - a
    f = np.clip(((q[:, None] - a) * ab).sum(axis=2) / (ab * ab).sum(axis=2), 0.0, 1.0)
    return np.sqrt(((a + f[..., None] * ab - q[:, None]) ** 2).sum(axis=2)).min(axis=1)


# --- validation (docs/design.md §13) --------------------------------------------------------------

@pytest.mark.parametrize(("field", "value"), [
    ("bound_low", 0.1), ("bound_low", 0.0), ("bound_high", -0.2), ("bound_high", 0.0),
    ("bound_low", -3.0), ("bound_high", 2.8), ("road_width", -1.0), ("road_width", math.nan),
    ("bound_high", math.inf), ("fit_hausdorff", -0.1),
])
def test_invalid_road_fields_raise_naming_the_field(urban_lap, field, value):
    with pytest.raises(ValueError, match=field):
        dataclasses.replace(urban_lap, **{field: value})


def test_inverted_bounds_raise(urban_lap):
    with pytest.raises(ValueError, match="bound_low"):
        dataclasses.replace(urban_lap, bound_low=1.75, bound_high=-1.75)


@pytest.mark.parametrize(("field", "mutate"), [
    ("s_knots", lambda a: a["s_knots"][::-1].copy()),
    ("s_knots", lambda a: a["s_knots"] + 1.0),
    ("s_knots", lambda a: a["s_knots"][:-1]),
    ("points", lambda a: a["points"][:, :1]),
    ("points", lambda a: np.where(np.arange(len(a["points"]))[:, None] == 3, np.nan, a["points"])),
    ("points", lambda a: np.vstack((a["points"][:-1], a["points"][-1:] + 1.0))),
    ("tangents", lambda a: np.vstack((a["tangents"][:-1], a["tangents"][-1:] * 2.0))),
    ("tangents", lambda a: np.zeros_like(a["tangents"])),
])
def test_invalid_knot_arrays_raise_naming_the_field(urban_lap, field, mutate):
    arrays = knot_arrays(urban_lap)
    arrays[field] = mutate(arrays)
    with pytest.raises(ValueError, match=field):
        Track("bad", **arrays)


def test_arrays_are_read_only_and_track_is_frozen(urban_lap):
    for arr in (urban_lap.s_knots, urban_lap.points, urban_lap.tangents):
        with pytest.raises(ValueError):
            arr[0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        urban_lap.road_width = 7.0


def test_constructor_copies_its_inputs(urban_lap):
    arrays = knot_arrays(urban_lap)
    track = Track("copy", **arrays)
    arrays["points"][5] += 10.0
    np.testing.assert_array_equal(track.points, urban_lap.points)


def test_pickle_round_trip_keeps_geometry_and_read_only_arrays(urban_lap):
    clone = pickle.loads(pickle.dumps(urban_lap))
    np.testing.assert_array_equal(clone.position([1.0, 200.0]), urban_lap.position([1.0, 200.0]))
    assert not clone.points.flags.writeable


# --- queries ---------------------------------------------------------------------------------

def test_queries_keep_the_shape_of_s(urban_lap):
    assert urban_lap.position(3.0).shape == (2,)
    assert urban_lap.heading(np.zeros((3, 4))).shape == (3, 4)
    assert urban_lap.curvature([1.0, 2.0]).shape == (2,)
    assert urban_lap.to_global(np.zeros((2, 5)), 1.0).shape == (2, 5, 2)
    s, y = urban_lap.to_frenet(np.zeros(3), np.zeros(3))
    assert s.shape == y.shape == (3,)


def test_queries_wrap_s_modulo_lap_length(urban_lap):
    s = np.array([0.3, 120.0, 333.3])
    for laps in (-2, 1, 5):
        np.testing.assert_allclose(urban_lap.position(s + laps * urban_lap.length),
                                   urban_lap.position(s), atol=1e-9)


def test_non_finite_queries_raise(urban_lap):
    with pytest.raises(ValueError, match="finite"):
        urban_lap.position(np.nan)
    with pytest.raises(ValueError, match="finite"):
        urban_lap.to_frenet(np.inf, 0.0)


def test_angle_wrap_is_half_open_at_minus_pi():
    a = np.array([math.pi, -math.pi, 3 * math.pi, 0.3 + 4 * math.pi, -0.3 - 2 * math.pi, 0.0])
    np.testing.assert_allclose(wrap_angle(a), [math.pi, math.pi, math.pi, 0.3, -0.3, 0.0],
                               atol=1e-12)


def test_heading_error_is_psi_minus_road_heading_wrapped(urban_lap):
    s = np.linspace(0.0, urban_lap.length, 50)
    theta = urban_lap.heading(s)
    np.testing.assert_allclose(urban_lap.heading_error(s, theta + 0.3 + 4 * math.pi), 0.3,
                               atol=1e-9)
    err = urban_lap.heading_error(s, theta - 2.0)
    np.testing.assert_allclose(err, -2.0, atol=1e-9)
    assert (np.abs(urban_lap.heading_error(s, np.linspace(-20, 20, 50))) <= math.pi).all()


def test_edges_lie_half_a_road_width_either_side(urban_lap):
    left, right = urban_lap.edges()
    np.testing.assert_array_equal(left[0], left[-1])
    _, y_left = urban_lap.to_frenet(left[:, 0], left[:, 1])
    _, y_right = urban_lap.to_frenet(right[:, 0], right[:, 1])
    np.testing.assert_allclose(y_left, 2.75, atol=1e-6)
    np.testing.assert_allclose(y_right, -2.75, atol=1e-6)


# --- road width along s (docs/design.md §2.4) --------------------------------------------------

def widened(track: Track, left, right) -> Track:
    """``track`` with knot widths given by functions of s."""
    s = track.s_knots
    return dataclasses.replace(track, width_left=left(s), width_right=right(s))


def test_constant_road_gives_the_scalars_exactly(urban_lap):
    s = np.linspace(-30.0, 900.0, 1001)
    left, right = urban_lap.half_widths(s)
    low, high = urban_lap.bounds(s)
    assert (left == 2.75).all() and (right == 2.75).all()
    assert (low == urban_lap.bound_low).all() and (high == urban_lap.bound_high).all()
    table = urban_lap.table()
    assert table.dw_left is chs.NO_WIDTH_OFFSET and table.dw_right is chs.NO_WIDTH_OFFSET
    for si in (0.0, 17.3, 449.99, 1234.5):
        assert chs.width_offsets(table, si) == (0.0, 0.0)


def test_widths_are_linear_between_knots_and_bounds_keep_the_margins(urban_lap):
    length = urban_lap.length
    track = widened(urban_lap, lambda s: 3.0 + np.sin(2 * np.pi * s / length),
                    lambda s: 3.0 + 0.5 * np.cos(4 * np.pi * s / length))
    s = np.linspace(0.0, 3 * length, 2000)
    left, right = track.half_widths(s)
    knots = track.s_knots
    np.testing.assert_allclose(left, np.interp(s % length, knots, track.width_left), atol=1e-12)
    low, high = track.bounds(s)
    np.testing.assert_allclose(high, left - 1.0, atol=1e-12)  # margin 2.75 - 1.75
    np.testing.assert_allclose(low, -(right - 1.0), atol=1e-12)
    # the kernels' table follows the same widths, to the table's linear interpolation
    table = track.table()
    offsets = np.array([chs.width_offsets(table, si) for si in s])
    np.testing.assert_allclose(offsets[:, 0] + 2.75, left, atol=2e-5)
    np.testing.assert_allclose(offsets[:, 1] + 2.75, right, atol=2e-5)


def test_edges_follow_the_widths(urban_lap):
    length = urban_lap.length
    track = widened(urban_lap, lambda s: 2.5 + 0.5 * np.sin(2 * np.pi * s / length),
                    lambda s: np.full_like(s, 3.5))
    left, right = track.edges(spacing=1.0)
    s_left, y_left = track.to_frenet(left[:, 0], left[:, 1])
    _, y_right = track.to_frenet(right[:, 0], right[:, 1])
    expected, _ = track.half_widths(s_left)
    np.testing.assert_allclose(y_left, expected, atol=1e-6)
    np.testing.assert_allclose(y_right, -3.5, atol=1e-6)


@pytest.mark.parametrize(("field", "value", "problem"), [
    ("width_left", np.ones(5), "width_left"),
    ("width_right", "nan", "width_right"),
    ("width_left", 0.9, "margin"),  # below the 1 m margin: the bound would leave the road
])
def test_invalid_widths_raise_naming_the_field(urban_lap, field, value, problem):
    n = urban_lap.s_knots.shape[0]
    arr = value if isinstance(value, np.ndarray) else np.full(n, float(value))
    with pytest.raises(ValueError, match=problem) as info:
        dataclasses.replace(urban_lap, **{field: arr})
    assert field in str(info.value)


def test_open_width_array_raises(urban_lap):
    w = np.full(urban_lap.s_knots.shape[0], 3.0)
    w[-1] = 3.5
    with pytest.raises(ValueError, match="closed"):
        dataclasses.replace(urban_lap, width_left=w)


def test_knots_csv_with_widths_round_trips_exactly(tmp_path, urban_lap):
    length = urban_lap.length
    track = widened(urban_lap, lambda s: 2.5 + np.cos(np.pi * s / length) ** 2,
                    lambda s: 3.0 + 0 * s)
    path = tmp_path / "wide.csv"
    track.write_knots_csv(path)
    back = Track.from_csv(path)
    np.testing.assert_array_equal(back.width_left, track.width_left)
    np.testing.assert_array_equal(back.width_right, track.width_right)
    clone = pickle.loads(pickle.dumps(track))
    assert not clone.width_left.flags.writeable


# --- constructors and CSV ----------------------------------------------------------------------

def test_csv_of_points_gives_the_same_fit_as_from_points(tmp_path, make_circle_xy):
    xy = make_circle_xy(20.0, 800)
    path = tmp_path / "ring.csv"
    np.savetxt(path, xy, delimiter=",", header="x,y", comments="", fmt="%.12f")
    from_file = Track.from_csv(path)
    direct = Track.from_points(xy)
    assert from_file.name == "ring"
    np.testing.assert_allclose(from_file.points, direct.points, atol=1e-9)
    assert from_file.length == pytest.approx(2 * math.pi * 20.0, rel=1e-4)
    # the fit is exact to ~1 mm, so the symmetric Hausdorff distance is set by the gaps
    # between the points: half the spacing, 2 pi R / 800 / 2 = 7.85 cm
    assert from_file.fit_hausdorff == pytest.approx(math.pi * 20.0 / 800, abs=0.002)


def test_knots_csv_round_trip_is_exact(tmp_path, urban_lap):
    path = tmp_path / "knots.csv"
    urban_lap.write_knots_csv(path, comment="test")
    back = Track.from_csv(path)
    for name in ("s_knots", "points", "tangents"):
        np.testing.assert_array_equal(getattr(back, name), getattr(urban_lap, name))
    assert back.fit_hausdorff == pytest.approx(urban_lap.fit_hausdorff, abs=1e-6)


@pytest.mark.parametrize(("content", "problem"), [
    ("a,b\n1,2\n3,4\n", "x,y"),
    ("x,y\n" + "1,2\n" * 3, "at least"),
    ("x,y\n1,2\n3,oops\n", "non-numeric"),
    ("x,y\n1,2\n3,nan\n", "non-finite"),
    ("x,y\n1,2\n3\n", "fields"),
    ("# only a comment\n", "header"),
])
def test_malformed_csv_raises_naming_file_and_problem(tmp_path, content, problem):
    path = tmp_path / "broken.csv"
    path.write_text(content)
    with pytest.raises(ValueError, match=problem) as info:
        Track.from_csv(path)
    assert "broken.csv" in str(info.value)


def test_from_points_reports_the_fit(make_circle_xy):
    track = Track.from_points(make_circle_xy(20.0, 800))
    report = track.fit_report
    assert report.method == "direct" and report.n_points == report.n_used == 800
    assert report.rms_residual < 0.01 and report.max_residual < 0.01
    assert "direct fit of 800/800 points" in report.summary()
    radius, _ = track.smallest_radius()
    assert radius == pytest.approx(20.0, rel=0.01)


def test_from_points_rejects_bad_input(make_circle_xy):
    with pytest.raises(ValueError, match="xy"):
        Track.from_points(np.zeros((50, 3)))
    with pytest.raises(ValueError, match="ds"):
        Track.from_points(make_circle_xy(10.0, 100), ds=-1.0)
    with pytest.raises(ValueError, match="bound_high"):
        Track.from_points(make_circle_xy(10.0, 100), bound_high=3.0)
    with pytest.raises(ValueError, match="smoothing"):
        Track.from_points(make_circle_xy(10.0, 100), smoothing=-1.0)
    with pytest.raises(ValueError, match="width_left"):
        Track.from_points(make_circle_xy(10.0, 100), width_left=np.ones(99))


def test_load_track_accepts_name_path_or_track(tmp_path, urban_lap):
    assert load_track("urban_lap").length == pytest.approx(urban_lap.length)
    assert load_track(urban_lap) is urban_lap
    assert load_track(URBAN_LAP_KNOTS_CSV).n_knots == urban_lap.n_knots
    for bad in ("urban", 42, tmp_path / "missing.csv", None):
        with pytest.raises(ValueError, match="track") as info:
            load_track(bad)
        assert "urban_lap" in str(info.value)


# --- the urban lap (docs/design.md §2.3) ----------------------------------------------------------

def test_urban_lap_length_and_knot_count(urban_lap):
    assert urban_lap.length == pytest.approx(450.0, abs=10.0)
    assert 110 <= urban_lap.n_knots <= 118
    assert np.diff(urban_lap.s_knots) == pytest.approx(4.0, abs=0.1)


def test_urban_lap_is_counter_clockwise(urban_lap):
    p = urban_lap.position(np.linspace(0.0, urban_lap.length, 4001)[:-1])
    area = 0.5 * np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])
    assert area > 0.9 * 150.0 * 81.1  # shoelace: positive for counter-clockwise


def test_urban_lap_turns_have_the_paper_radii_in_driving_order(urban_lap):
    turns = urban_lap.turns()
    assert [t.number for t in turns] == [1, 2, 3, 4]
    assert all(t.direction == 1 for t in turns)
    assert turns[0].min_radius == pytest.approx(9.2, rel=0.05)
    assert turns[1].min_radius == pytest.approx(5.3, rel=0.05)
    for t in turns[2:]:
        assert 5.3 < t.min_radius < 9.2
    # independently: the smallest radius sampled every 1 cm inside each turn
    for t in turns:
        s = np.arange(t.s_start, t.s_end, 0.01)
        assert 1.0 / np.abs(urban_lap.curvature(s)).max() == pytest.approx(t.min_radius,
                                                                             rel=0.01)
    starts = [t.s_start for t in turns]
    assert starts == sorted(starts)
    assert all(a.s_end < b.s_start for a, b in zip(turns, turns[1:], strict=False))


def test_s_zero_is_the_start_of_the_longest_straight(urban_lap):
    turns = urban_lap.turns()
    length = urban_lap.length
    gaps = [(turns[(i + 1) % 4].s_start - turns[i].s_end) % length for i in range(4)]
    assert np.argmax(gaps) == 3  # the straight from turn 4 to turn 1 crosses s = 0
    assert length - turns[3].s_end < 3.0  # and starts where turn 4 ends
    assert np.abs(urban_lap.curvature(np.linspace(0.0, 100.0, 400))).max() < 0.01


def test_urban_lap_fits_the_shipped_survey_within_5cm(urban_lap, urban_survey):
    assert urban_survey.shape == (12_000, 2)
    curve = urban_lap.position(np.arange(0.0, urban_lap.length, 0.005))
    d = polyline_distances(curve, urban_survey)
    assert d.max() <= 0.05  # survey -> curve, independently of to_frenet
    assert d.max() <= urban_lap.fit_hausdorff + 1e-4
    assert urban_lap.fit_hausdorff <= 0.05
    assert urban_lap.hausdorff(urban_survey) == pytest.approx(urban_lap.fit_hausdorff,
                                                              abs=1e-5)


def test_shipped_survey_is_reproduced_by_the_generator(urban_survey):
    np.testing.assert_allclose(synthesise_survey(), urban_survey, atol=6e-5)  # 4-decimal CSV


def test_design_centreline_is_closed_with_the_design_radii():
    sigma, xy, kappa = urban_lap_centreline(spacing=0.002)
    np.testing.assert_allclose(xy[-1], xy[0], atol=1e-6)
    assert sigma[-1] == pytest.approx(450.0, abs=5.0)
    assert 1.0 / kappa.max() == pytest.approx(min(r for r, _ in URBAN_LAP_DESIGN), rel=1e-6)
    heading = np.unwrap(np.arctan2(*np.gradient(xy, sigma, axis=0).T[::-1]))
    assert heading[-1] - heading[0] == pytest.approx(2 * math.pi, abs=1e-4)


def test_refitting_the_shipped_survey_reproduces_the_shipped_knots(urban_lap, urban_survey):
    refit = Track.from_points(urban_survey)
    assert refit.n_knots == urban_lap.n_knots
    np.testing.assert_allclose(refit.s_knots, urban_lap.s_knots, atol=1e-3)
    np.testing.assert_allclose(refit.points, urban_lap.points, atol=1e-3)
    np.testing.assert_allclose(refit.tangents, urban_lap.tangents, atol=1e-3)
