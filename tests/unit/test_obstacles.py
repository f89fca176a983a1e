"""EllipseObstacle validation, the kernel array layout and constant-speed propagation."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from ga_drive_env.kernels.obstacles import (
    IO_A,
    IO_B,
    IO_S,
    IO_THETA,
    IO_VS,
    IO_VY,
    IO_Y,
    NO,
    propagate,
)
from ga_drive_env.obstacles import EllipseObstacle, as_array, check_on_track

LENGTH = 500.0


def test_column_constants_index_the_fields_they_name():
    """Distinct field values: a swapped or duplicated IO_* constant reads the wrong one."""
    ob = EllipseObstacle(s=10.0, y=-1.3, theta=0.1, v_s=3.0, v_y=0.2, a=2.5, b=1.1)
    row = as_array([ob])[0]
    assert row.shape == (NO,)
    assert (row[IO_S], row[IO_Y], row[IO_THETA], row[IO_VS], row[IO_VY], row[IO_A],
            row[IO_B]) == (ob.s, ob.y, ob.theta, ob.v_s, ob.v_y, ob.a, ob.b)
    assert sorted((IO_S, IO_Y, IO_THETA, IO_VS, IO_VY, IO_A, IO_B)) == list(range(NO))


def test_defaults_are_a_static_2_by_1_ellipse_on_the_road_axis():
    ob = EllipseObstacle(s=10.0, y=-1.3)
    assert (ob.theta, ob.v_s, ob.v_y, ob.a, ob.b, ob.name) == (0.0, 0.0, 0.0, 2.0, 1.0, "")


def test_is_frozen():
    ob = EllipseObstacle(s=1.0, y=0.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        ob.s = 2.0  # type: ignore[misc]


@pytest.mark.parametrize("field, value", [("a", -1.0), ("a", 0.0), ("b", -0.5), ("b", 0.0)])
def test_non_positive_semi_axis_is_rejected_by_name(field, value):
    with pytest.raises(ValueError, match=rf"EllipseObstacle\.{field} must be > 0, got {value}"):
        EllipseObstacle(s=1.0, y=0.0, **{field: value})


@pytest.mark.parametrize("field", ["s", "y", "theta", "v_s", "v_y", "a", "b"])
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_field_is_rejected_by_name(field, value):
    kwargs = {"s": 1.0, "y": 0.0, field: value}
    with pytest.raises(ValueError, match=rf"EllipseObstacle\.{field} must be finite"):
        EllipseObstacle(**kwargs)


def test_non_numeric_field_is_rejected_by_name():
    with pytest.raises(ValueError, match=r"EllipseObstacle\.v_s must be a real number"):
        EllipseObstacle(s=1.0, y=0.0, v_s="3")  # type: ignore[arg-type]


def test_as_array_keeps_order_and_columns():
    obs = [EllipseObstacle(s=10.0, y=-1.3, theta=0.1, v_s=3.0, v_y=0.2, a=2.5, b=1.1, name="A"),
           EllipseObstacle(s=20.0, y=1.3, v_s=2.0, name="B")]
    arr = as_array(obs)
    assert arr.shape == (2, NO) and arr.dtype == np.float64
    np.testing.assert_array_equal(arr[0], [10.0, -1.3, 0.1, 3.0, 0.2, 2.5, 1.1])
    np.testing.assert_array_equal(arr[1], [20.0, 1.3, 0.0, 2.0, 0.0, 2.0, 1.0])


def test_as_array_of_nothing_is_0_by_7():
    arr = as_array([])
    assert arr.shape == (0, NO) and arr.dtype == np.float64


def test_propagate_moves_at_constant_speed_and_wraps_s():
    obs = as_array([EllipseObstacle(s=495.0, y=-1.3, theta=0.2, v_s=3.0, v_y=0.1, name="A"),
                    EllipseObstacle(s=5.0, y=1.3, v_s=-2.0),
                    EllipseObstacle(s=100.0, y=0.0)])
    before = obs.copy()
    for t in (0.0, 0.12, 1.0, 2.4, 10.0):
        out = np.full_like(obs, np.nan)
        propagate(obs, t, LENGTH, out)
        np.testing.assert_array_equal(obs, before)
        expected_s = [(495.0 + 3.0 * t) % LENGTH, (5.0 - 2.0 * t) % LENGTH, 100.0]
        np.testing.assert_allclose(out[:, IO_S], expected_s, atol=1e-12)
        np.testing.assert_allclose(out[:, IO_Y], [-1.3 + 0.1 * t, 1.3, 0.0], atol=1e-12)
        np.testing.assert_array_equal(out[:, IO_THETA:], obs[:, IO_THETA:])
        assert np.all((out[:, IO_S] >= 0.0) & (out[:, IO_S] < LENGTH))
    assert out[0, IO_S] == pytest.approx(25.0)  # 495 + 30 - 500
    assert out[1, IO_S] == pytest.approx(485.0)  # 5 - 20 + 500


def test_propagate_in_place_equals_two_half_steps():
    obs = as_array([EllipseObstacle(s=490.0, y=0.5, v_s=8.0, v_y=-0.3)])
    once = np.empty_like(obs)
    propagate(obs, 2.0, LENGTH, once)
    twice = obs.copy()
    propagate(twice, 1.0, LENGTH, twice)
    propagate(twice, 1.0, LENGTH, twice)
    np.testing.assert_allclose(twice, once, atol=1e-12)


def test_propagate_of_nothing_is_nothing():
    out = np.zeros((0, NO))
    propagate(np.zeros((0, NO)), 1.0, LENGTH, out)
    assert out.shape == (0, NO) and out.dtype == np.float64


def test_check_on_track_accepts_the_road_up_to_its_edges_only():
    on_edges = [EllipseObstacle(s=0.0, y=-3.5), EllipseObstacle(s=499.9, y=3.5)]
    assert check_on_track(on_edges, LENGTH, 7.0) is None
    assert check_on_track([], LENGTH, 7.0) is None
    for beyond in (EllipseObstacle(s=10.0, y=math.nextafter(3.5, 4.0)),
                   EllipseObstacle(s=math.nextafter(0.0, -1.0), y=0.0)):
        with pytest.raises(ValueError, match="off the track"):
            check_on_track([*on_edges, beyond], LENGTH, 7.0)


@pytest.mark.parametrize("s, y, field", [(-0.1, 0.0, "s"), (500.0, 0.0, "s"),
                                         (600.0, 0.0, "s"), (10.0, 3.6, "y"),
                                         (10.0, -3.6, "y")])
def test_check_on_track_names_the_obstacle_off_the_track(s, y, field):
    obs = [EllipseObstacle(s=1.0, y=0.0, name="A"), EllipseObstacle(s=s, y=y, name="B")]
    with pytest.raises(ValueError, match=rf"obstacle 1 \(B\) is off the track: .*{field}"):
        check_on_track(obs, LENGTH, 7.0)


def test_check_on_track_describes_an_unnamed_obstacle_by_position():
    with pytest.raises(ValueError, match=r"obstacle 0 \(at s=10 m, y=4 m\)"):
        check_on_track([EllipseObstacle(s=10.0, y=4.0)], LENGTH, 7.0)


@pytest.mark.parametrize("length, width", [(0.0, 7.0), (-1.0, 7.0), (LENGTH, 0.0),
                                           (math.nan, 7.0)])
def test_check_on_track_rejects_a_bad_track(length, width):
    with pytest.raises(ValueError, match="length|road_width"):
        check_on_track([], length, width)
