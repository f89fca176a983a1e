"""Every ``python`` block of docs/extending.md runs and its own asserts hold.

Each block is a complete example that ends with ``assert`` statements on its result, so a
change of the API it shows fails here. Blocks run in a fresh namespace, in a temporary
working directory (they write small files), with the policy registry restored afterwards
(the registry example adds an entry at run time).
"""

from __future__ import annotations

import re
import sys
import types
from pathlib import Path

import pytest

from planners import registry

DOC = Path(__file__).resolve().parents[2] / "docs" / "extending.md"
FENCE = re.compile(r"^```python\n(.*?)^```\s*$", re.M | re.S)


def python_blocks(text: str) -> list[tuple[int, str]]:
    """(first line number, code) of each ```python block of a Markdown text."""
    return [(text.count("\n", 0, m.start()) + 2, m.group(1)) for m in FENCE.finditer(text)]


BLOCKS = python_blocks(DOC.read_text(encoding="utf-8"))


def _block_id(block: tuple[int, str]) -> str:
    """``<section heading>-line<N>``, e.g. ``a-new-policy-line70``."""
    above = DOC.read_text(encoding="utf-8").splitlines()[:block[0]]
    heading = next((h for h in reversed(above) if h.startswith("## ")), "## top")
    slug = re.sub(r"[^a-z]+", "-", heading[3:].lower()).strip("-")
    return f"{slug}-line{block[0]}"


def test_doc_has_the_four_examples():
    text = DOC.read_text(encoding="utf-8")
    for title in ("A new policy", "A new scenario", "A new metric", "A new track"):
        assert f". {title}" in text
    assert len(BLOCKS) >= 4
    assert all(re.search(r"^assert ", code, re.M) for _, code in BLOCKS), \
        "every example must end with asserts on its result"


def test_python_blocks_are_found_only_in_python_fences():
    text = "x\n```python\na = 1\n```\n```diff\n+b = 2\n```\n```python\nc = 3\n```\n"
    assert python_blocks(text) == [(3, "a = 1\n"), (9, "c = 3\n")]


@pytest.mark.parametrize("block", BLOCKS, ids=_block_id)
def test_example_runs(block, tmp_path, monkeypatch, capsys):
    line, code = block
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(registry, "POLICIES", dict(registry.POLICIES))
    # a real module, as when the reader runs the block from a file: dataclasses and
    # typing.get_type_hints look the class's module up in sys.modules
    module = types.ModuleType(f"extending_line{line}")
    monkeypatch.setitem(sys.modules, module.__name__, module)
    padded = "\n" * (line - 1) + code  # tracebacks show the line numbers of the document
    exec(compile(padded, str(DOC), "exec"), module.__dict__)
    assert capsys.readouterr().out, "each example prints what it shows"
