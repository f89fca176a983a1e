"""Check the built wheel and sdist file by file against the files git tracks.

Usage: ``python .ci/check_dist.py DIST_DIR`` from the checkout, after ``python -m build -o
DIST_DIR``. The wheel must hold exactly the tracked files of the two packages (their code,
``py.typed``, the track and scenario data, the shipped PPO model); the sdist exactly the
tracked files but those MANIFEST.in leaves out. A file missing or a stray one (a cache, a
file that is not tracked) fails the check, naming it. Exit 0 when both match, else 1.
"""

from __future__ import annotations

import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path

PACKAGES = ("ga_drive_env/", "planners/")
"""What the wheel installs: the tracked files under these folders."""
SDIST_LEFT_OUT = (".ci/", ".gitignore", "docs/figures/")
"""Tracked files MANIFEST.in keeps out of the sdist (CI's own files, the result figures)."""
SDIST_WRITTEN = ("PKG-INFO", "setup.cfg", "ga_drive.egg-info/")
"""What setuptools writes into the sdist beside the tracked files."""


def tracked_files() -> set[str]:
    """The paths git tracks in the checkout, relative to its root."""
    listing = subprocess.run(["git", "ls-files"], check=True, capture_output=True, text=True)
    return set(listing.stdout.splitlines())


def wheel_files(wheel: Path) -> set[str]:
    """The files of ``wheel`` but its ``.dist-info`` metadata."""
    with zipfile.ZipFile(wheel) as archive:
        return {name for name in archive.namelist()
                if not name.split("/")[0].endswith(".dist-info")}


def sdist_files(sdist: Path) -> set[str]:
    """The files of ``sdist`` relative to its top folder, but what setuptools writes."""
    with tarfile.open(sdist) as archive:
        names = {member.name.partition("/")[2] for member in archive.getmembers()
                 if member.isfile()}
    return {name for name in names if not name.startswith(SDIST_WRITTEN)}


def compare(what: str, found: set[str], expected: set[str]) -> bool:
    """Print the files ``what`` lacks and those it should not hold; True when none."""
    for name in sorted(expected - found):
        print(f"{what}: missing {name}")
    for name in sorted(found - expected):
        print(f"{what}: not expected {name}")
    if found == expected:
        print(f"{what}: {len(found)} files, as expected")
    return found == expected


def main(argv: list[str]) -> int:
    """Check the one wheel and the one sdist in ``argv[0]``."""
    if len(argv) != 1:
        print(__doc__)
        return 2
    dist = Path(argv[0])
    wheels, sdists = sorted(dist.glob("*.whl")), sorted(dist.glob("*.tar.gz"))
    if len(wheels) != 1 or len(sdists) != 1:
        print(f"{dist}: expected one wheel and one sdist, found {wheels + sdists}")
        return 1
    tracked = tracked_files()
    wheel_ok = compare(wheels[0].name, wheel_files(wheels[0]),
                       {name for name in tracked if name.startswith(PACKAGES)})
    sdist_ok = compare(sdists[0].name, sdist_files(sdists[0]),
                       {name for name in tracked if not name.startswith(SDIST_LEFT_OUT)})
    return 0 if wheel_ok and sdist_ok else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
