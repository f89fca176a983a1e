"""Checks shared by the config dataclasses; each error names ``Owner.field``, rule and value."""

from __future__ import annotations

import math

import numpy as np


def check_count(owner: str, name: str, value, minimum: int) -> None:
    """Raise ValueError naming ``owner.name`` unless ``value`` is an integer >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{owner}.{name} must be an integer >= {minimum}, got {value!r}")


def check_positive(owner: str, name: str, value) -> None:
    """Raise ValueError naming ``owner.name`` unless ``value`` is finite and > 0."""
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{owner}.{name} must be finite and > 0, got {value!r}")


def _range_text(low: float | None, high: float | None, low_open: bool, high_open: bool) -> str:
    if low is None and high is None:
        return "finite"
    if high is None:
        return f"{'>' if low_open else '>='} {low:g}"
    if low is None:
        return f"{'<' if high_open else '<='} {high:g}"
    return f"in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"


def check_real(owner: str, name: str, value, low: float | None = None,
               high: float | None = None, *, low_open: bool = False,
               high_open: bool = False) -> float:
    """``value`` as a float if it is a real number (not a bool), finite and in range.

    Raises:
        TypeError: naming ``owner.name`` when ``value`` is not a real number.
        ValueError: naming ``owner.name``, the allowed range and ``value`` otherwise.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{owner}.{name} must be a real number, got {value!r} "
                        f"({type(value).__name__})")
    v = float(value)
    if not (math.isfinite(v)
            and (low is None or (v > low if low_open else v >= low))
            and (high is None or (v < high if high_open else v <= high))):
        raise ValueError(f"{owner}.{name} must be finite and "
                         f"{_range_text(low, high, low_open, high_open)}, got {value!r}")
    return v


def check_int(owner: str, name: str, value, low: int, high: int) -> int:
    """``value`` as an int if it is an integer (not a bool) in [low, high].

    Raises:
        TypeError: naming ``owner.name`` when ``value`` is not an integer.
        ValueError: naming ``owner.name``, the allowed range and ``value`` otherwise.
    """
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{owner}.{name} must be an integer, got {value!r} "
                        f"({type(value).__name__})")
    if not low <= value <= high:
        raise ValueError(f"{owner}.{name} must be in [{low}, {high}], got {value!r}")
    return int(value)


def check_bool(owner: str, name: str, value) -> bool:
    """``value`` if it is a bool; TypeError naming ``owner.name`` otherwise (1, "no", ...)."""
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{owner}.{name} must be True or False, got {value!r} "
                        f"({type(value).__name__})")
    return bool(value)


def check_choice(owner: str, name: str, value, choices) -> str:
    """``value`` if it is one of ``choices``; ValueError naming them otherwise."""
    if not isinstance(value, str) or value not in choices:
        raise ValueError(f"{owner}.{name} must be one of {list(choices)}, got {value!r}")
    return value
