"""The optional extras of ``pyproject.toml``: found without importing them, and how to install one.

Every "needs the 'X' extra" line of the package is :func:`requirement`'s, so the install
command of an extra is written once, here.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Sequence
from typing import NamedTuple

TORCH = "torch>=2.8,<2.14"
"""The torch requirement of the ``rl`` extra in ``pyproject.toml`` (a test keeps them equal)."""
TORCH_CPU_INDEX = "https://download.pytorch.org/whl/cpu"
"""PyTorch's wheel index of CPU builds."""


class Extra(NamedTuple):
    """One optional extra."""

    modules: tuple[str, ...]
    """Top-level modules it provides (checked with ``importlib.util.find_spec``)."""
    install: str
    """The command that installs it."""


EXTRAS = {
    "rl": Extra(("torch", "stable_baselines3"),
                f"pip install '{TORCH}' --index-url {TORCH_CPU_INDEX} && "
                "pip install 'ga-drive[rl]'"),
    "ray": Extra(("ray",), "pip install 'ga-drive[ray]'"),
    "highway": Extra(("highway_env",), "pip install 'ga-drive[highway]'"),
    "nmpc": Extra(("casadi",), "pip install 'ga-drive[nmpc]'"),
    "tracks": Extra(("gpxpy",), "pip install 'ga-drive[tracks]'"),
    "osm": Extra(("osmium",), "pip install 'ga-drive[osm]'"),
    "video": Extra(("imageio", "PIL", "moviepy"), "pip install 'ga-drive[video]'"),
}
"""The optional extras by name. ``pip install 'ga-drive[X]'`` also adds an extra to a checkout
installed with ``pip install -e .``. For ``rl``, the CPU build of torch first (from PyTorch's
CPU wheel index; a plain ``pip install torch`` is a CUDA build of several GB), in the range of
the ``rl`` extra, so that installing the extra keeps it."""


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
