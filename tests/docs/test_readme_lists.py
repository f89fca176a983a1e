"""The README's lists of scenario and policy names are the scenario data's and the registry's.

A list of names in the README stands between ``<!-- scenarios -->`` and
``<!-- /scenarios -->`` (``policies`` likewise), in the data's order; a line elsewhere that
names three or more of them in backticks is a list outside the markers, which goes stale
unseen, and fails too. The generated results block is left out (its table is the run's).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from ga_drive_env.scenarios import SCENARIO_NAMES
from planners.registry import POLICIES, RL_ALGORITHMS

README = Path(__file__).resolve().parents[2] / "README.md"
EXPECTED = {
    "scenarios": list(SCENARIO_NAMES),
    "policies": [*POLICIES, *(f"{a}:PATH" for a in RL_ALGORITHMS)],
}
"""What each marked list must hold, in order."""


def text_without_results(text: str) -> str:
    """The README without its generated results block."""
    return re.sub(r"<!-- results:start -->.*?<!-- results:end -->", "", text, flags=re.S)


def marked_lists(text: str, kind: str) -> list[list[str]]:
    """The backticked names of each ``<!-- kind -->...<!-- /kind -->`` region."""
    return [re.findall(r"`([^`]+)`", body)
            for body in re.findall(rf"<!-- {kind} -->(.*?)<!-- /{kind} -->", text, re.S)]


def unmarked_lines_listing(text: str, names: list[str]) -> list[str]:
    """Lines outside every marked region that name three or more of ``names`` in backticks."""
    outside = re.sub(r"<!-- (\w+) -->.*?<!-- /\1 -->", "", text, flags=re.S)
    return [line for line in outside.splitlines()
            if len(set(re.findall(r"`([^`]+)`", line)) & set(names)) >= 3]


@pytest.mark.parametrize("kind", sorted(EXPECTED))
def test_the_readme_lists_every_name_of_the_data_in_its_order(kind):
    text = text_without_results(README.read_text(encoding="utf-8"))
    lists = marked_lists(text, kind)
    assert lists, f"README.md has no <!-- {kind} --> list"
    for names in lists:
        assert names == EXPECTED[kind]
    assert unmarked_lines_listing(text, EXPECTED[kind]) == []


def test_a_stale_or_unmarked_list_is_found():
    names = ["lap", "friction", "parked", "traffic", "wet_patch"]
    stale = "a (<!-- scenarios -->`lap`, `friction`,\n`parked`<!-- /scenarios -->) b"
    assert marked_lists(stale, "scenarios") == [["lap", "friction", "parked"]]
    loose = "the four: `lap`, `friction`, `parked`, `traffic`\n"
    assert unmarked_lines_listing(stale + "\n" + loose, names) == [loose.strip()]
    assert unmarked_lines_listing(stale, names) == []
