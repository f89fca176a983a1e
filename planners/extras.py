"""The optional extras of ``pyproject.toml``: found without importing them, and how to install one.

Every "needs the 'X' extra" line of the package is :func:`requirement`'s, so the install
command of an extra is written once, here.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Sequence
from typing import NamedTuple


class Extra(NamedTuple):
    """One optional extra."""

    modules: tuple[str, ...]
    """Top-level modules it provides (checked with ``importlib.util.find_spec``)."""
    install: str
    """The command that installs it."""


EXTRAS = {
    "rl": Extra(("torch", "stable_baselines3"),
                "pip install torch==2.13.0 && pip install -e '.[rl]'"),
    "ray": Extra(("ray",), "pip install -e '.[ray]' (or pip install 'ray>=2.9')"),
    "highway": Extra(("highway_env",), "pip install -e '.[highway]'"),
}
"""The extras whose absence the commands report before any work (torch first for ``rl``: the
CPU build)."""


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


def requirement(extra: str, what: str, missing: Sequence[str] = ()) -> str:
    """One line: ``what`` needs ``extra`` (the ``missing`` modules named) and its install."""
    detail = f" ({', '.join(missing)} missing)" if missing else ""
    return f"{what} needs the '{extra}' extra{detail}: {EXTRAS[extra].install}"


def missing_extra(extra: str, what: str) -> str | None:
    """None when the modules of ``extra`` are importable, else :func:`requirement`'s line."""
    missing = missing_modules(EXTRAS[extra].modules)
    return requirement(extra, what, missing) if missing else None
