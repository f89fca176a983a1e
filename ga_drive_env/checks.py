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
