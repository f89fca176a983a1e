"""planners.evaluation.stats against values computed by hand from the formulas."""

import math

import numpy as np
import pytest
from scipy import stats as sps

from planners.evaluation.stats import (
    Estimate,
    bootstrap_mean,
    mcnemar_exact_p,
    paired_difference,
    paired_rate_difference,
    wilson_interval,
)

# z of 95 %: 1.959964, z^2 = 3.841459; of 90 %: 1.644854, z^2 = 2.705543
# Wilson bounds: (k + z^2/2 -+ z sqrt(k (n - k) / n + z^2 / 4)) / (n + z^2)


def test_wilson_9_of_10():
    # centre (9 + 1.920729) / 13.841459 = 0.788985
    # half width 1.959964 sqrt(0.9 + 0.960365) / 13.841459 = 1.959964 * 1.363952 / 13.841459
    #   = 0.193136
    rate = wilson_interval(9, 10)
    assert rate.value == 0.9 and rate.n == 10
    assert rate.low == pytest.approx(0.595850, abs=1e-6)
    assert rate.high == pytest.approx(0.982124, abs=1e-6)


def test_wilson_0_of_20_and_20_of_20():
    # k = 0: centre = half width = 1.920729 / 23.841459 = 0.080563, so [0, 0.161125];
    # k = n mirrors it: [1 - 0.161125, 1]
    none = wilson_interval(0, 20)
    assert none.value == 0 and none.low == 0
    assert none.high == pytest.approx(0.161125, abs=1e-6)
    every = wilson_interval(20, 20)
    assert every.value == 1 and every.high == 1
    assert every.low == pytest.approx(0.838875, abs=1e-6)


def test_wilson_confidence_sets_z():
    # 90 %, 9/10: centre (9 + 1.352771) / 12.705543 = 0.814823,
    # half width 1.644854 sqrt(0.9 + 0.676386) / 12.705543 = 0.162542
    rate = wilson_interval(9, 10, confidence=0.90)
    assert rate.low == pytest.approx(0.652281, abs=1e-6)
    assert rate.high == pytest.approx(0.977365, abs=1e-6)


@pytest.mark.parametrize("k, n", [(1, 3), (7, 50), (49, 50), (13, 13)])
def test_wilson_matches_scipy(k, n):
    reference = sps.binomtest(k, n).proportion_ci(method="wilson")
    rate = wilson_interval(k, n)
    assert (rate.low, rate.high) == pytest.approx((reference.low, reference.high), abs=1e-12)


def test_wilson_without_trials_is_missing():
    rate = wilson_interval(0, 0)
    assert math.isnan(rate.value) and math.isnan(rate.low) and math.isnan(rate.high)
    assert rate.n == 0 and rate.percent() == "-"


@pytest.mark.parametrize("k, n, confidence", [(3, 2, 0.95), (-1, 2, 0.95), (1, 2, 1.0)])
def test_wilson_rejects_bad_input(k, n, confidence):
    with pytest.raises(ValueError):
        wilson_interval(k, n, confidence)


def test_estimate_text():
    assert Estimate(0.92, 0.85, 0.96, 100).percent() == "92.0 % [85.0, 96.0]"
    assert Estimate(-0.05, -0.1, 0.002, 40).percent(unit=" pp") == "-5.0 pp [-10.0, 0.2]"
    assert Estimate(12.345, 11.0, 13.5, 8).text(1) == "12.3 [11.0, 13.5]"
    assert Estimate(7.0, math.nan, math.nan, 1).text(2) == "7.00"
    assert Estimate(math.nan, math.nan, math.nan, 0).text() == "-"


def paired_flags(both, a_only, b_only, neither):
    """Two success arrays with the given 2x2 counts."""
    a = [True] * both + [True] * a_only + [False] * b_only + [False] * neither
    b = [True] * both + [False] * a_only + [True] * b_only + [False] * neither
    return np.array(a), np.array(b)


def test_paired_rate_difference_hand_computed_negative_phi():
    # both 2, a only 5, b only 3, neither 0 (n 10): p_a 0.7, p_b 0.5, D 0.2
    # Wilson 7/10 [0.396778, 0.892209], 5/10 [0.236593, 0.763407]
    # phi = (2*0 - 5*3) / sqrt(7 * 3 * 5 * 5) = -15 / 22.912878 = -0.654654
    # low = 0.2 - sqrt(0.303222^2 + 2*0.654654*0.303222*0.263407 + 0.263407^2) = -0.315657
    # high = 0.2 + sqrt(0.192209^2 + 2*0.654654*0.192209*0.263407 + 0.263407^2) = 0.615471
    difference = paired_rate_difference(*paired_flags(2, 5, 3, 0))
    assert difference.value == pytest.approx(0.2) and difference.n == 10
    assert difference.low == pytest.approx(-0.315657, abs=1e-6)
    assert difference.high == pytest.approx(0.615471, abs=1e-6)
    # swapping the policies negates the difference and mirrors the interval
    swapped = paired_rate_difference(*paired_flags(2, 5, 3, 0)[::-1])
    assert (swapped.value, swapped.low, swapped.high) == pytest.approx(
        (-0.2, -0.615471, 0.315657), abs=1e-6)


def test_paired_rate_difference_small_positive_correlation_counts_as_none():
    # both 5, a only 3, b only 1, neither 1 (n 10): e h - f g = 2 <= n/2, so phi = 0
    # Wilson 8/10 [0.490162, 0.943318], 6/10 [0.312674, 0.831820]
    # low = 0.2 - sqrt(0.309838^2 + 0.231820^2) = -0.186962
    # high = 0.2 + sqrt(0.143318^2 + 0.287326^2) = 0.521086
    difference = paired_rate_difference(*paired_flags(5, 3, 1, 1))
    assert difference.low == pytest.approx(-0.186962, abs=1e-6)
    assert difference.high == pytest.approx(0.521086, abs=1e-6)


def test_paired_rate_difference_published_examples():
    # Fagerland, Lydersen & Laake (2017), Statistical Analysis of Contingency Tables, ch. 8,
    # complete response before and after consolidation therapy (Cavo et al. 2012):
    # 59, 6, 16, 80 -> -0.0621 (95 % CI -0.1186 to -0.0046), Newcombe square-and-add
    cavo = paired_rate_difference(*paired_flags(59, 6, 16, 80))
    assert (cavo.value, cavo.low, cavo.high) == pytest.approx((-0.0621, -0.1186, -0.0046),
                                                              abs=5e-5)
    # Newcombe (1998), Table II, example (a): 36, 12, 2, 0 -> 0.2000, method 10 0.0569 to 0.3404
    newcombe = paired_rate_difference(*paired_flags(36, 12, 2, 0))
    assert (newcombe.value, newcombe.low, newcombe.high) == pytest.approx(
        (0.2, 0.0569, 0.3404), abs=5e-5)


def test_paired_rate_difference_without_pairs_is_missing():
    difference = paired_rate_difference([], [])
    assert math.isnan(difference.value) and difference.n == 0


def test_paired_success_must_pair_up():
    with pytest.raises(ValueError, match="pair up"):
        paired_rate_difference([True, False], [True])
    with pytest.raises(ValueError, match="success_b"):
        mcnemar_exact_p([True], [0.5])


def test_mcnemar_exact_p():
    # 6 vs 16 discordant pairs: sum_{k<=6} C(22, k) = 1 + 22 + 231 + 1540 + 7315 + 26334 + 74613
    #   = 110056, p = 2 * 110056 / 2^22 = 0.0524788
    assert mcnemar_exact_p(*paired_flags(59, 6, 16, 80)) == pytest.approx(0.0524788, abs=1e-7)
    # 0 vs 5: p = 2 / 2^5 = 0.0625; the concordant pairs do not matter
    assert mcnemar_exact_p(*paired_flags(0, 0, 5, 0)) == pytest.approx(0.0625)
    assert mcnemar_exact_p(*paired_flags(10, 5, 0, 10)) == pytest.approx(0.0625)
    # 3 vs 3: 2 * 42 / 64 > 1 -> 1; no discordant pair -> 1; no pairs -> NaN
    assert mcnemar_exact_p(*paired_flags(1, 3, 3, 1)) == 1.0
    assert mcnemar_exact_p(*paired_flags(4, 0, 0, 2)) == 1.0
    assert math.isnan(mcnemar_exact_p([], []))


def test_bootstrap_mean_contains_the_mean_and_is_seeded():
    values = np.random.default_rng(1).exponential(2.0, size=40)
    mean = bootstrap_mean(values, n_resamples=2000, seed=3)
    assert mean.value == pytest.approx(values.mean()) and mean.n == 40
    assert mean.low < mean.value < mean.high
    assert bootstrap_mean(values, n_resamples=2000, seed=3) == mean
    assert bootstrap_mean(values, n_resamples=2000, seed=4) != mean


def test_bootstrap_mean_width_is_that_of_the_mean():
    # standard normal values: the 95 % interval of the mean is about 2 * 1.96 / sqrt(n) wide
    rng = np.random.default_rng(2)
    for n in (25, 400):
        mean = bootstrap_mean(rng.standard_normal(n), n_resamples=2000)
        expected = 2 * 1.96 / math.sqrt(n)
        assert 0.8 * expected < mean.high - mean.low < 1.2 * expected


def test_bootstrap_mean_degenerate_cases():
    assert bootstrap_mean([2.5, 2.5, 2.5]) == Estimate(2.5, 2.5, 2.5, 3)
    single = bootstrap_mean([4.0, math.nan])
    assert single.value == 4.0 and single.n == 1
    assert math.isnan(single.low) and math.isnan(single.high)
    empty = bootstrap_mean([math.nan])
    assert math.isnan(empty.value) and empty.n == 0
    with pytest.raises(ValueError, match="infinite"):
        bootstrap_mean([1.0, math.inf])


def test_bootstrap_mean_drops_missing_values():
    values = [1.0, 2.0, 4.0, 8.0]
    with_missing = bootstrap_mean(values + [math.nan, math.nan], n_resamples=500)
    assert with_missing == bootstrap_mean(values, n_resamples=500)
    assert with_missing.n == 4 and with_missing.value == pytest.approx(3.75)


def test_paired_difference_is_a_minus_b_over_complete_pairs():
    a = np.array([3.0, 5.0, math.nan, 9.0, 4.0])
    b = np.array([1.0, 2.0, 7.0, math.nan, 0.0])
    difference = paired_difference(a, b, n_resamples=500)
    # pairs 0, 1, 4: differences 2, 3, 4
    assert difference.value == pytest.approx(3.0) and difference.n == 3
    assert difference == bootstrap_mean([2.0, 3.0, 4.0], n_resamples=500)
    # a constant offset gives a zero-width interval at the offset
    assert paired_difference(b[[0, 1, 4]] + 1.5, b[[0, 1, 4]]) == Estimate(1.5, 1.5, 1.5, 3)
    with pytest.raises(ValueError, match="pair up"):
        paired_difference([1.0], [1.0, 2.0])
