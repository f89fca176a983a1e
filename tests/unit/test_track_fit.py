"""The fit of noisy, sparse and awkward surveys, and the quality gate's errors (issue #14).

The reference road is a closed curve of varying curvature (left and right turns, radii from
18 m, 491 m long), known in closed form; the fit is judged against the curve itself, not
against the noisy points.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from ga_drive_env.tracks import smoothing
from ga_drive_env.tracks.fitting import MAX_KNOTS
from ga_drive_env.tracks.quality import QualityGate
from ga_drive_env.tracks.track import Track
from ga_drive_env.tracks.urban_lap import urban_lap_centreline


def road_radius(phi: np.ndarray, scale: float = 70.0) -> np.ndarray:
    return scale * (1 + 0.22 * np.cos(3 * phi) + 0.08 * np.sin(2 * phi + 0.5)
                    + 0.03 * np.cos(7 * phi + 1))


def reference_road(scale: float = 70.0, n: int = 200_000) -> tuple[np.ndarray, np.ndarray]:
    """Dense points (n, 2) of the closed reference road and their arc length (n + 1,)."""
    phi = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    r = road_radius(phi, scale)
    xy = np.column_stack((r * np.cos(phi), r * np.sin(phi)))
    chords = np.hypot(*np.diff(np.vstack((xy, xy[:1])), axis=0).T)
    return xy, np.concatenate(([0.0], np.cumsum(chords)))


TRUE_XY, TRUE_ARC = reference_road()
TRUE_LENGTH = float(TRUE_ARC[-1])


def survey(spacing: float, sigma: float, seed: int = 1, s: np.ndarray | None = None
           ) -> np.ndarray:
    """Points of the reference road every ``spacing`` metres, plus Gaussian noise per axis."""
    s = np.arange(0.0, TRUE_LENGTH, spacing) if s is None else s
    closed = np.vstack((TRUE_XY, TRUE_XY[:1]))
    xy = np.column_stack((np.interp(s, TRUE_ARC, closed[:, 0]),
                          np.interp(s, TRUE_ARC, closed[:, 1])))
    return xy + np.random.default_rng(seed).normal(0.0, sigma, xy.shape)


def deviation(track: Track) -> float:
    """Largest distance between the fitted centreline and the true road, both ways [m]."""
    fitted = track.position(np.arange(0.0, track.length, 0.005))
    return max(cKDTree(TRUE_XY).query(fitted)[0].max(), cKDTree(fitted).query(TRUE_XY)[0].max())


def test_reference_road_has_varying_curvature():
    d = np.gradient(TRUE_XY, axis=0)
    dd = np.gradient(d, axis=0)
    kappa = (d[:, 0] * dd[:, 1] - d[:, 1] * dd[:, 0]) / np.hypot(*d.T) ** 3
    assert kappa.min() < -0.05 and kappa.max() > 0.035  # right and left turns, R < 30 m
    assert TRUE_LENGTH == pytest.approx(490.7, abs=0.1)


# --- acceptance: length within 1 %, deviation below 0.5 m + sigma ------------------------------

@pytest.mark.parametrize(("spacing", "sigma"), [(0.5, 0.3), (0.5, 1.0), (5.0, 0.3)])
def test_noisy_survey_fits_the_true_road(spacing, sigma):
    track = Track.from_points(survey(spacing, sigma))
    assert abs(track.length / TRUE_LENGTH - 1.0) < 0.01
    assert deviation(track) < 0.5 + sigma
    report = track.fit_report
    assert report.method == "smoothed"
    assert report.noise == pytest.approx(sigma, rel=0.15)
    assert report.rms_residual == pytest.approx(sigma, rel=0.3)  # the normal part of the noise
    assert np.diff(track.s_knots) == pytest.approx(4.0, abs=0.2)  # still the paper's knots


@pytest.mark.parametrize(("spacing", "sigma"), [(0.1, 1.0), (0.1, 0.3)])
def test_dense_noisy_survey_fits_the_true_road(spacing, sigma):
    track = Track.from_points(survey(spacing, sigma, seed=3))
    assert abs(track.length / TRUE_LENGTH - 1.0) < 0.01
    assert deviation(track) < 0.5 + sigma


@pytest.mark.parametrize("sigma", [0.3, 1.0])
def test_shipped_survey_with_gnss_noise_gives_the_urban_lap(urban_survey, sigma):
    """The issue's case: 0.3 m gave a 3.6 km lap, 1 m raised after 48 s."""
    xy = urban_survey + np.random.default_rng(0).normal(0.0, sigma, urban_survey.shape)
    track = Track.from_points(xy)
    design_s, design_xy, _ = urban_lap_centreline(spacing=0.01)
    assert abs(track.length / design_s[-1] - 1.0) < 0.01
    fitted = track.position(np.arange(0.0, track.length, 0.01))
    distance = max(cKDTree(design_xy).query(fitted)[0].max(),
                   cKDTree(fitted).query(design_xy)[0].max())
    assert distance < 0.5 + sigma


def test_road_step_sees_through_the_noise():
    xy = survey(0.1, 1.0)
    assert smoothing.median_spacing(xy) > 1.0  # the noise, not the road
    assert smoothing.road_step(xy, 1.0) == pytest.approx(0.1, rel=0.1)


def test_precise_dense_survey_keeps_the_papers_direct_fit():
    track = Track.from_points(survey(0.25, 0.0))
    assert track.fit_report.method == "direct" and track.fit_report.smoothing == 0.0
    assert deviation(track) < 0.01


def test_sparse_precise_survey_is_smoothed_and_exact():
    track = Track.from_points(survey(5.0, 0.0))
    assert track.fit_report.method == "smoothed"
    assert abs(track.length / TRUE_LENGTH - 1.0) < 1e-3
    assert deviation(track) < 0.05


def test_uneven_spacing_and_duplicates_and_a_stopped_car():
    rng = np.random.default_rng(7)
    s = np.sort(rng.uniform(0.0, TRUE_LENGTH, 700))  # gaps from millimetres to metres
    xy = survey(0.0, 0.3, s=s)
    xy = np.repeat(xy, 2, axis=0)  # every point logged twice
    stop = xy[200] + rng.normal(0.0, 0.3, (300, 2))  # the car waits, the fix wanders
    xy = np.vstack((xy[:200], stop, xy[200:]))
    track = Track.from_points(xy)
    assert abs(track.length / TRUE_LENGTH - 1.0) < 0.01
    assert deviation(track) < 0.8


def test_outliers_are_rejected_and_counted():
    xy = survey(0.5, 0.3, seed=2)
    rng = np.random.default_rng(5)
    jumps = rng.choice(np.arange(10, len(xy) - 10), 20, replace=False)
    xy[jumps] += rng.choice([-1.0, 1.0], (20, 2)) * rng.uniform(10.0, 40.0, (20, 2))
    track = Track.from_points(xy)
    assert track.fit_report.n_outliers >= 20
    assert abs(track.length / TRUE_LENGTH - 1.0) < 0.01
    assert deviation(track) < 0.8


def test_outliers_in_a_precise_survey_switch_to_the_robust_fit():
    xy = survey(0.1, 0.005)
    xy[1000] += (8.0, -6.0)
    track = Track.from_points(xy)
    assert track.fit_report.method == "smoothed" and track.fit_report.n_outliers >= 1
    assert deviation(track) < 0.1


def test_a_log_that_runs_past_its_start_is_trimmed():
    xy = survey(0.5, 0.3)
    overlap = survey(0.5, 0.3, seed=9)[:60]  # 30 m driven again after the start
    track = Track.from_points(np.vstack((xy, overlap)))
    assert track.fit_report.n_trimmed >= 55
    assert abs(track.length / TRUE_LENGTH - 1.0) < 0.01


def test_small_noisy_circle_keeps_its_length():
    a = np.linspace(0.0, 2 * np.pi, 200, endpoint=False)
    xy = 20.0 * np.column_stack((np.cos(a), np.sin(a)))
    xy += np.random.default_rng(0).normal(0.0, 1.0, xy.shape)
    track = Track.from_points(xy)
    assert track.length == pytest.approx(2 * np.pi * 20.0, rel=0.01)


def test_given_smoothing_length_is_used():
    xy = survey(0.5, 0.3)
    track = Track.from_points(xy, smoothing=2.0)
    assert track.fit_report.smoothing == 2.0 and track.fit_report.method == "smoothed"
    direct = Track.from_points(survey(0.25, 0.0), smoothing=0.0)
    assert direct.fit_report.method == "direct"


def test_noise_estimate_ignores_the_roads_shape():
    assert smoothing.noise_sigma(survey(0.5, 0.0)) < 0.01
    assert smoothing.noise_sigma(survey(0.5, 0.5)) == pytest.approx(0.5, rel=0.1)


# --- the quality gate: each bad shape gives its named error ------------------------------------

def test_a_path_that_does_not_close_names_both_ends():
    xy = survey(0.5, 0.0)[: int((TRUE_LENGTH - 15.0) / 0.5)]  # the last 15 m missing
    with pytest.raises(ValueError, match="does not close") as info:
        Track.from_points(xy)
    assert f"({xy[-1, 0]:.2f}, {xy[-1, 1]:.2f})" in str(info.value)
    assert "max_closing_gap" in str(info.value)
    bridged = Track.from_points(xy, gate=QualityGate(max_closing_gap=20.0))
    assert abs(bridged.length / TRUE_LENGTH - 1.0) < 0.01


def test_figure_8_is_named_and_can_be_allowed():
    t = np.linspace(0.0, 2 * np.pi, 2000, endpoint=False)
    xy = np.column_stack((60 * np.sin(t), 30 * np.sin(2 * t)))
    with pytest.raises(ValueError, match="figure-8") as info:
        Track.from_points(xy)
    assert "(0.00, 0.00)" in str(info.value).replace("-0.00", "0.00")
    assert "allow_crossing" in str(info.value)
    track = Track.from_points(xy, gate=QualityGate(allow_crossing=True))
    assert track.table().theta[-1] == pytest.approx(track.table().theta[0], abs=1e-6)


def test_self_intersecting_centreline_names_where():
    t = np.linspace(0.0, 2 * np.pi, 2000, endpoint=False)
    xy = np.column_stack((60 * np.cos(t) + 25 * np.cos(7 * t), 60 * np.sin(t) + 25 * np.sin(7 * t)))
    with pytest.raises(ValueError, match="crosses itself at") as info:
        Track.from_points(xy)
    assert "s = " in str(info.value)


def test_turn_tighter_than_half_the_road_names_s():
    a = np.linspace(0.0, 2 * np.pi, 400, endpoint=False)
    xy = 2.5 * np.column_stack((np.cos(a), np.sin(a)))
    with pytest.raises(ValueError, match=r"radius 2\.\d+ m at s = .* half width on its inside, "
                                         r"2\.75 m"):
        Track.from_points(xy, ds=1.0)
    ok = Track.from_points(xy, ds=1.0, road_width=4.0, bound_low=-1.0, bound_high=1.0)
    assert ok.smallest_radius()[0] == pytest.approx(2.5, rel=0.02)
    Track.from_points(xy, ds=1.0, gate=QualityGate(check_turn_radius=False))


def test_turn_radius_is_checked_against_the_inner_width():
    a = np.linspace(0.0, 2 * np.pi, 800, endpoint=False)
    xy = 6.0 * np.column_stack((np.cos(a), np.sin(a)))  # counter-clockwise: inside is left
    n = len(xy)
    Track.from_points(xy, width_left=np.full(n, 2.0), width_right=np.full(n, 8.0))
    with pytest.raises(ValueError, match="inside"):
        Track.from_points(xy, width_left=np.full(n, 6.5), width_right=np.full(n, 2.0))


def test_residual_above_the_threshold_names_where():
    with pytest.raises(ValueError, match=r"residual is 0\.\d+ m rms .* at s = ") as info:
        Track.from_points(survey(0.5, 0.3), gate=QualityGate(max_residual=0.1))
    assert "max_residual" in str(info.value)


def test_too_many_outliers_raise():
    xy = survey(0.5, 0.3)
    with pytest.raises(ValueError, match="outliers"):
        xy2 = xy.copy()
        rng = np.random.default_rng(1)
        idx = rng.choice(np.arange(10, len(xy) - 10), 40, replace=False)
        xy2[idx] += 30.0
        Track.from_points(xy2, gate=QualityGate(max_outlier_fraction=0.01))


def test_a_huge_lap_fails_at_once_instead_of_hanging():
    a = np.linspace(0.0, 2 * np.pi, 300, endpoint=False)
    with pytest.raises(ValueError, match=f"the most is {MAX_KNOTS}"):
        Track.from_points(1e7 * np.column_stack((np.cos(a), np.sin(a))))


@pytest.mark.parametrize("xy", [np.zeros((0, 2)), np.ones((40, 2)),
                                np.column_stack((np.arange(5.0), np.zeros(5)))])
def test_too_few_distinct_points_raise(xy):
    with pytest.raises(ValueError, match="at least 10 distinct points"):
        Track.from_points(xy)


def test_gate_validates_its_fields():
    with pytest.raises(ValueError, match="QualityGate.max_residual"):
        QualityGate(max_residual=0.0)
    with pytest.raises(ValueError, match="QualityGate.max_outlier_fraction"):
        QualityGate(max_outlier_fraction=1.5)


def test_widths_from_points_land_on_the_knots():
    xy = survey(0.5, 0.0)
    s = np.arange(len(xy)) * 0.5
    left = 3.0 + np.sin(2 * math.pi * s / TRUE_LENGTH)
    right = np.full(len(xy), 2.5)
    track = Track.from_points(xy, width_left=left, width_right=right)
    assert track.road_width == pytest.approx(np.mean(left + right))
    got, got_right = track.half_widths(s)
    np.testing.assert_allclose(got, left, atol=0.01)
    np.testing.assert_allclose(got_right, 2.5, atol=1e-12)
    low, high = track.bounds(s)
    np.testing.assert_allclose(high, got - 1.0, atol=1e-9)  # the default 1 m margin
    np.testing.assert_allclose(low, -(got_right - 1.0), atol=1e-9)
