"""The modules of planners/ import each other without a circle.

The graph is read from the source (every ``import`` statement, module-level or inside a
function, ``TYPE_CHECKING`` blocks included), not from what an import run happens to touch.
An edge goes from a module to the module it names (``from planners.a import b`` names the
module ``planners.a.b`` when that is a module, else ``planners.a``); the parent packages an
import also initialises are not edges, so a package's ``__init__`` re-exporting its modules
is no circle.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = "planners"


def module_files(root: Path, package: str) -> dict[str, tuple[Path, bool]]:
    """Dotted module name -> (its file, whether it is a package's ``__init__``)."""
    modules = {}
    for path in sorted((root / package).rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        modules[".".join(parts[:-1] if is_package else parts)] = (path, is_package)
    return modules


def import_graph(root: Path, package: str) -> dict[str, set[str]]:
    """Each module of ``package`` -> the modules of ``package`` it imports."""
    modules = module_files(root, package)

    def known(name: str) -> str | None:  # the module itself, else its nearest package
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name or None

    graph = {}
    for name, (path, is_package) in modules.items():
        targets = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets.update(known(alias.name) for alias in node.names)
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:  # relative: from the module's package upwards
                    here = name.split(".") if is_package else name.split(".")[:-1]
                    base = ".".join(here[:len(here) - node.level + 1] + ([base] if base else []))
                for alias in node.names:
                    full = f"{base}.{alias.name}"
                    targets.add(full if full in modules else known(base))
        graph[name] = targets - {None, name}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_planners_imports_have_no_circle():
    graph = import_graph(ROOT, PACKAGE)
    assert "planners.evaluation.pool" in graph and "planners.registry" in graph
    assert cycles(graph) == []


@pytest.mark.parametrize("statement", [
    "from planners.evaluation import pool",  # a module named through its package
    "from planners.evaluation.pool import run_jobs",  # a name of a module
    "import planners.evaluation.pool",
    "from . import pool",  # relative, from a module of the same package
])
def test_a_circle_through_any_import_form_is_found(tmp_path, statement):
    """The check sees a circle however the import back is written, lazily too."""
    evaluation = tmp_path / PACKAGE / "evaluation"
    evaluation.mkdir(parents=True)
    (tmp_path / PACKAGE / "__init__.py").write_text("")
    (evaluation / "__init__.py").write_text("")
    (evaluation / "pool.py").write_text(
        "def run_jobs():\n    from planners.evaluation import ray\n")
    (evaluation / "ray.py").write_text(f"def task():\n    {statement}\n")
    (evaluation / "other.py").write_text("from planners.evaluation.pool import run_jobs\n")
    graph = import_graph(tmp_path, PACKAGE)
    assert graph["planners.evaluation.other"] == {"planners.evaluation.pool"}
    assert cycles(graph) == [["planners.evaluation.pool", "planners.evaluation.ray"]]
