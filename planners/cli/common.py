"""What the commands share: finding optional extras without importing them."""

from __future__ import annotations

import importlib.util
from collections.abc import Sequence

RL_EXTRA_HINT = "pip install torch==2.13.0 && pip install -e '.[rl]'"
"""How to install SB3 and torch (the ``rl`` extra; torch first, the CPU build)."""


def missing_modules(names: Sequence[str]) -> list[str]:
    """The modules of ``names`` that cannot be imported here (found without importing)."""
    missing = []
    for name in names:
        try:
            found = importlib.util.find_spec(name) is not None
        except (ImportError, ValueError):  # a parent package missing, or blocked
            found = False
        if not found:
            missing.append(name)
    return missing
