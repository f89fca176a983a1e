"""Hypothesis: track invariants over arbitrary abscissae, offsets and world points."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from ga_drive_env.cost import CostWeights
from ga_drive_env.kernels import chs
from ga_drive_env.kernels.cost import lateral_bounds
from ga_drive_env.tracks.track import Track
from ga_drive_env.vehicle import default_vehicle

FAST = settings(max_examples=60, deadline=None)
abscissae = st.floats(-5_000.0, 5_000.0, allow_nan=False)
offsets = st.floats(-2.75, 2.75, allow_nan=False)


@FAST
@given(s=abscissae, y=offsets)
def test_projection_round_trip(urban_lap, s, y):
    xy = urban_lap.to_global(s, y)
    s_back, y_back = urban_lap.to_frenet(xy[0], xy[1])
    ds = (float(s_back) - s + 0.5 * urban_lap.length) % urban_lap.length - 0.5 * urban_lap.length
    assert abs(ds) < 1e-3
    assert abs(float(y_back) - y) < 1e-3


@FAST
@given(s=st.floats(-1e12, 1e12, allow_nan=False, allow_infinity=False)
       | st.floats(-1e-300, 1e-300) | st.sampled_from([450.18259261150121, -0.0, 0.0]))
def test_wrap_s_lands_in_half_open_lap(urban_lap, s):
    r = chs.wrap_s(s, urban_lap.length)
    assert 0.0 <= r < urban_lap.length


@FAST
@given(x=st.floats(-20.0, 180.0), y=st.floats(-20.0, 110.0))
def test_to_frenet_returns_s_in_lap_and_a_distance_for_any_world_point(urban_lap, x, y):
    s, offset = urban_lap.to_frenet(x, y)
    assert 0.0 <= float(s) < urban_lap.length
    foot = urban_lap.position(s)
    assert abs(math.hypot(x - foot[0], y - foot[1]) - abs(float(offset))) < 1e-6


@FAST
@given(s=abscissae, step=st.floats(1e-4, 0.5))
def test_heading_is_continuous(urban_lap, s, step):
    table = urban_lap.table()
    kappa_max = float(np.abs(table.kappa).max())
    h0, h1 = urban_lap.heading(np.array([s, s + step]))
    change = abs(math.remainder(h1 - h0, 2.0 * math.pi))
    assert change <= 1.05 * kappa_max * step + 1e-9


@FAST
@given(angle=st.floats(0.0, 2.0 * math.pi, exclude_max=True), y=offsets)
def test_circle_projection_matches_polar_coordinates(circle_track, circle_radius, angle, y):
    r = circle_radius - y  # left of a counter-clockwise circle is towards the centre
    s, offset = circle_track.to_frenet(r * math.cos(angle), r * math.sin(angle))
    ds = (float(s) - angle * circle_radius + 0.5 * circle_track.length) % circle_track.length
    assert abs(ds - 0.5 * circle_track.length) < 0.02
    assert abs(float(offset) - y) < 0.005


# --- road width along s (docs/design.md §2.4) -------------------------------------------------

@FAST
@given(s=abscissae)
def test_constant_road_bounds_are_the_scalars_bit_for_bit(urban_lap, s):
    table = urban_lap.table()
    assert chs.width_offsets(table, s) == (0.0, 0.0)
    cp = CostWeights().kernel(default_vehicle(), (urban_lap.bound_low, urban_lap.bound_high))
    assert lateral_bounds(table, s, cp) == (cp.b_yl, cp.b_yh)


@FAST
@given(value=st.floats(-10.0, 10.0, allow_nan=False), i=st.integers(0, 10_000),
       f=st.floats(0.0, 1.0))
def test_one_entry_table_array_is_a_constant(value, i, f):
    assert chs.table_value(np.array([value]), i, f) == value


@FAST
@given(s=abscissae)
def test_varying_width_table_follows_the_knots(urban_lap, s):
    length = urban_lap.length
    k = urban_lap.s_knots
    track = dataclasses.replace(urban_lap, width_left=3.0 + np.sin(2 * np.pi * k / length),
                                width_right=2.5 + 0.5 * np.cos(6 * np.pi * k / length))
    dw_left, dw_right = chs.width_offsets(track.table(), s)
    left, right = track.half_widths(s)
    assert abs(dw_left + 2.75 - float(left)) < 1e-3
    assert abs(dw_right + 2.75 - float(right)) < 1e-3


@settings(max_examples=8, deadline=None)
@given(sigma=st.floats(0.0, 1.0), seed=st.integers(0, 2**16), n=st.integers(150, 1500))
def test_noisy_circle_fit_keeps_its_length(sigma, seed, n):
    a = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    xy = 40.0 * np.column_stack((np.cos(a), np.sin(a)))
    xy += np.random.default_rng(seed).normal(0.0, sigma, xy.shape)
    track = Track.from_points(xy)
    assert abs(track.length / (2 * np.pi * 40.0) - 1.0) < 0.01
    assert track.fit_report.rms_residual < 2.0 * sigma + 0.01
