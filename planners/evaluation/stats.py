"""Statistics of benchmark suites: rates and means with confidence intervals, paired differences.

Pure functions over arrays. Rates use Wilson score intervals; means use a BCa bootstrap over
episodes (``scipy.stats.bootstrap``); two policies on the same episodes are compared pairwise:
the mean of the per-episode differences (bootstrap), the difference of success rates with
Newcombe's interval for paired proportions and the exact McNemar test.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy import stats as sps

MISSING_TEXT = "-"
"""A table cell of a missing (NaN) value, as ``planners.evaluation.report.format_cell``."""


class Estimate(NamedTuple):
    """A point estimate with a confidence interval [low, high] and the data it rests on.

    Any of the three numbers is NaN when the data cannot give it (no data; one value: no
    interval).
    """

    value: float
    low: float
    high: float
    n: int
    """Observations used: trials of a rate, values of a mean after missing ones are dropped,
    pairs of a paired difference."""

    def text(self, precision: int = 2, unit: str = "") -> str:
        """``"value unit [low, high]"`` to ``precision`` decimals; ``-`` for a missing number."""
        def number(x: float) -> str:
            return MISSING_TEXT if math.isnan(x) else f"{x:.{precision}f}"

        if math.isnan(self.value):
            return MISSING_TEXT
        interval = "" if math.isnan(self.low) else f" [{number(self.low)}, {number(self.high)}]"
        return f"{number(self.value)}{unit}{interval}"

    def percent(self, precision: int = 1, unit: str = " %") -> str:
        """A rate (or rate difference, ``unit=" pp"``) times 100: ``"92.0 % [85.0, 96.0]"``."""
        return Estimate(100 * self.value, 100 * self.low, 100 * self.high, self.n).text(
            precision, unit)


def _check_confidence(confidence: float) -> None:
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> Estimate:
    """The rate ``successes / n`` with its Wilson score interval (no continuity correction).

    With z the two-sided normal quantile of ``confidence``, the bounds are
    ``(k + z^2/2 -+ z sqrt(k (n - k) / n + z^2 / 4)) / (n + z^2)``. ``n = 0`` gives a NaN
    estimate.
    """
    _check_confidence(confidence)
    if not 0 <= successes <= n:
        raise ValueError(f"successes must be in [0, n = {n}], got {successes}")
    if n == 0:
        return Estimate(math.nan, math.nan, math.nan, 0)
    z = float(sps.norm.ppf(0.5 + confidence / 2))
    centre = (successes + z * z / 2) / (n + z * z)
    half_width = z * math.sqrt(successes * (n - successes) / n + z * z / 4) / (n + z * z)
    # the bounds of k = 0 and k = n are 0 and 1 exactly; clipping removes rounding's 1e-17
    return Estimate(successes / n, max(0.0, centre - half_width), min(1.0, centre + half_width),
                    n)


def present_values(values) -> np.ndarray:
    """``values`` as a float array without its missing (NaN) entries.

    Raises:
        ValueError: an infinite value (a mean of it has no interval).
    """
    array = np.asarray(values, dtype=float).ravel()
    present = array[~np.isnan(array)]
    infinite = int(np.isinf(present).sum())
    if infinite:
        raise ValueError(f"values must be finite or NaN (missing), got {infinite} infinite")
    return present


def bootstrap_mean(values, confidence: float = 0.95, n_resamples: int = 9999,
                   seed: int = 0) -> Estimate:
    """The mean of ``values`` with a BCa bootstrap interval (``scipy.stats.bootstrap``).

    Missing values (NaN) are dropped; :attr:`Estimate.n` is the number kept. No value left: all
    NaN. One value: the value, NaN bounds (one observation has no spread). All values equal:
    a zero-width interval (no resample differs; BCa is undefined there). The interval is the
    same for the same data, ``n_resamples`` and ``seed``.
    """
    _check_confidence(confidence)
    if n_resamples < 1:
        raise ValueError(f"n_resamples must be >= 1, got {n_resamples}")
    present = present_values(values)
    n = len(present)
    if n == 0:
        return Estimate(math.nan, math.nan, math.nan, 0)
    mean = float(present.mean())
    if n == 1:
        return Estimate(mean, math.nan, math.nan, 1)
    if np.all(present == present[0]):
        return Estimate(mean, mean, mean, n)
    result = sps.bootstrap((present,), np.mean, n_resamples=n_resamples,
                           confidence_level=confidence, method="BCa",
                           random_state=np.random.default_rng(seed))
    interval = result.confidence_interval
    return Estimate(mean, float(interval.low), float(interval.high), n)


def paired_difference(a, b, confidence: float = 0.95, n_resamples: int = 9999,
                      seed: int = 0) -> Estimate:
    """mean(a - b) over pairs, with a bootstrap interval over the pairs (:func:`bootstrap_mean`).

    ``a[i]`` and ``b[i]`` are two policies' values on episode i; a pair with a missing (NaN)
    value is dropped, :attr:`Estimate.n` counts the pairs kept.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape:
        raise ValueError(f"a and b must pair up: shapes {a.shape} and {b.shape}")
    return bootstrap_mean(a - b, confidence, n_resamples, seed)


def _paired_flags(success_a, success_b) -> tuple[np.ndarray, np.ndarray]:
    flags = []
    for name, values in (("success_a", success_a), ("success_b", success_b)):
        array = np.asarray(values)
        if array.ndim != 1 or not np.isin(array, (0, 1)).all():
            raise ValueError(f"{name} must be a 1-d sequence of booleans (or 0/1)")
        flags.append(array.astype(bool))
    if len(flags[0]) != len(flags[1]):
        raise ValueError(f"success_a and success_b must pair up: lengths {len(flags[0])} and "
                         f"{len(flags[1])}")
    return flags[0], flags[1]


def paired_rate_difference(success_a, success_b, confidence: float = 0.95) -> Estimate:
    """p_a - p_b of two policies' successes on the same episodes, Newcombe's paired interval.

    Newcombe (1998), "Improved confidence intervals for the difference between binomial
    proportions based on paired data", Stat. Med. 17:2635, method 10: the Wilson intervals
    [l_a, u_a], [l_b, u_b] of both rates are combined with the correlation phi of the paired
    outcomes,
    ``low = D - sqrt((p_a - l_a)^2 - 2 phi (p_a - l_a)(u_b - p_b) + (u_b - p_b)^2)``,
    ``high = D + sqrt((u_a - p_a)^2 - 2 phi (u_a - p_a)(p_b - l_b) + (p_b - l_b)^2)``.
    With the 2x2 counts e (both succeed), f (a only), g (b only), h (neither),
    ``phi = (e h - f g) / sqrt((e + f)(g + h)(e + g)(f + h))``, its numerator shrunk by n / 2
    towards 0 when positive (to at most 0), and phi = 0 when a margin is empty. No pairs: NaN.
    """
    _check_confidence(confidence)
    a, b = _paired_flags(success_a, success_b)
    n = len(a)
    if n == 0:
        return Estimate(math.nan, math.nan, math.nan, 0)
    both, a_only = int(np.sum(a & b)), int(np.sum(a & ~b))
    b_only, neither = int(np.sum(~a & b)), int(np.sum(~a & ~b))
    rate_a = wilson_interval(both + a_only, n, confidence)
    rate_b = wilson_interval(both + b_only, n, confidence)
    margins = (both + a_only) * (b_only + neither) * (both + b_only) * (a_only + neither)
    cross = both * neither - a_only * b_only
    if margins == 0:
        phi = 0.0
    else:
        phi = (max(cross - n / 2, 0.0) if cross > 0 else cross) / math.sqrt(margins)
    difference = rate_a.value - rate_b.value
    below_a, above_a = rate_a.value - rate_a.low, rate_a.high - rate_a.value
    below_b, above_b = rate_b.value - rate_b.low, rate_b.high - rate_b.value
    low = difference - math.sqrt(below_a**2 - 2 * phi * below_a * above_b + above_b**2)
    high = difference + math.sqrt(above_a**2 - 2 * phi * above_a * below_b + below_b**2)
    return Estimate(difference, low, high, n)


def mcnemar_exact_p(success_a, success_b) -> float:
    """Two-sided exact McNemar p-value of two policies' successes on the same episodes.

    The binomial test of the discordant pairs: with f episodes where only a succeeds and g
    where only b does, ``p = min(1, 2 P(X <= min(f, g)))``, X ~ Binomial(f + g, 1/2). No
    discordant pair: 1. No pairs: NaN.
    """
    a, b = _paired_flags(success_a, success_b)
    if len(a) == 0:
        return math.nan
    a_only, b_only = int(np.sum(a & ~b)), int(np.sum(~a & b))
    if a_only + b_only == 0:
        return 1.0
    return min(1.0, 2.0 * float(sps.binom.cdf(min(a_only, b_only), a_only + b_only, 0.5)))
