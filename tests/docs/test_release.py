"""One version everywhere, and the rl extra's torch range the one the install lines show.

The version is written in ``ga_drive_env/_version.py``; the citation and the changelog name it
too. The torch range of ``pyproject.toml``'s ``rl`` extra is :data:`planners.extras.TORCH`,
which the "needs the 'rl' extra" lines and the README's RL install command show.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import ga_drive_env
from planners.extras import EXTRAS, TORCH, TORCH_CPU_INDEX

ROOT = Path(__file__).resolve().parents[2]
tomllib = pytest.importorskip("tomllib", reason="reading pyproject.toml needs Python 3.11+")


def pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_the_citation_names_the_version():
    cff = (ROOT / "CITATION.cff").read_text()
    assert re.findall(r'^version: "([^"]+)"$', cff, re.M) == [ga_drive_env.__version__]


def test_the_changelog_has_an_unreleased_section_and_one_for_the_version():
    headings = re.findall(r"^## \[([^\]]+)\]", (ROOT / "CHANGELOG.md").read_text(), re.M)
    assert headings[:2] == ["Unreleased", ga_drive_env.__version__]


def test_pyproject_reads_the_version_from_the_one_module():
    project = pyproject()
    assert project["project"]["dynamic"] == ["version"]
    assert project["tool"]["setuptools"]["dynamic"]["version"] == {
        "attr": "ga_drive_env._version.__version__"}


def test_every_optional_extra_but_test_has_its_install_line():
    extras = pyproject()["project"]["optional-dependencies"]
    assert set(extras) - {"test"} == set(EXTRAS)


def test_the_rl_extra_caps_torch_as_the_install_lines_say():
    rl = pyproject()["project"]["optional-dependencies"]["rl"]
    assert [r for r in rl if r.startswith("torch")] == [TORCH]
    assert re.search(r"<\d", TORCH), "an upper bound keeps an installed CPU torch"
    first_step = f"pip install '{TORCH}' --index-url {TORCH_CPU_INDEX}"
    assert EXTRAS["rl"].install.startswith(first_step)
    readme = (ROOT / "README.md").read_text()
    rl_section = readme[readme.index("\n## RL\n"):]
    assert rl_section.index(first_step) < rl_section.index('pip install "ga-drive[rl]"')
