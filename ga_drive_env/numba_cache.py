"""Where numba keeps the compiled kernels: a folder keyed by every source that went into them.

numba's on-disk cache (``cache=True``) checks only the source file of the kernel it loads (its
size and modification time): a kernel whose callee in another file changed, or that froze a
constant of another module (``ga_drive_env.state``'s indices, say), is loaded with the old
machine code and computes old numbers. So, unless ``NUMBA_CACHE_DIR`` is set, importing
``ga_drive_env`` points numba at :func:`default_cache_dir`, named after a hash of numba's and
llvmlite's versions and every ``.py`` file of ``ga_drive_env`` and ``planners``: after any
edit the kernels compile anew (a minute or two on 2 cores) into a new folder. Where that
folder cannot be written, numba falls back to its own, unkeyed locations.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from importlib.util import find_spec
from pathlib import Path

import llvmlite
import numba

PACKAGES = ("ga_drive_env", "planners")
"""The packages whose sources key the cache (the kernels and the constants they freeze)."""
KEY_LENGTH = 16
"""Hex digits of the source hash in the folder's name."""


def package_dirs() -> list[Path]:
    """Folders of those of :data:`PACKAGES` that are installed (nothing is imported)."""
    dirs = []
    for name in PACKAGES:
        spec = find_spec(name)
        if spec is not None and spec.submodule_search_locations:
            dirs.append(Path(next(iter(spec.submodule_search_locations))))
    return dirs


def source_key(roots: Sequence[Path]) -> str:
    """Hash of numba's and llvmlite's versions and the ``.py`` files under ``roots``.

    Each file counts with its path relative to its root's parent and its bytes, so a moved,
    added, removed or edited file changes the key.
    """
    digest = hashlib.sha256(f"numba {numba.__version__} llvmlite {llvmlite.__version__}"
                            .encode())
    for root in roots:
        for path in sorted(root.rglob("*.py")):
            digest.update(str(path.relative_to(root.parent)).encode() + b"\0")
            digest.update(path.read_bytes())
    return digest.hexdigest()[:KEY_LENGTH]


def default_cache_dir() -> Path:
    """``ga_drive_env/__pycache__/numba-<key>``, the key of :func:`package_dirs`' sources."""
    return Path(__file__).resolve().parent / "__pycache__" / f"numba-{source_key(package_dirs())}"
