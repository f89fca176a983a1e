"""The results document (docs/results.md) and the README's results block, from results."""

from __future__ import annotations

import platform
import re
import time
from collections.abc import Sequence
from pathlib import Path

from planners.evaluation.report import comparison_table, markdown_table

README_START = "<!-- results:start -->"
README_END = "<!-- results:end -->"


def machine_line() -> str:
    """Machine, Python and date, for the header of a results document."""
    import os

    return (f"{platform.machine()} {platform.processor() or ''} with {os.cpu_count()} cores, "
            f"Python {platform.python_version()}, {time.strftime('%Y-%m-%d')}")


def results_markdown(metrics: Sequence[dict], produced_by: str, figures: dict[str, str],
                     discussion: str, extra_sections: Sequence[str] = ()) -> str:
    """docs/results.md: the command, the comparison with the paper, every episode, figures.

    Args:
        metrics: the metric rows of every episode of the run.
        produced_by: Markdown naming the exact commands that produced the run and where and
            when they ran (:func:`machine_line`).
        figures: caption -> path relative to the document.
        discussion: hand-written Markdown on what the numbers mean (included verbatim).
        extra_sections: further Markdown sections (e.g. the highway-env results).
    """
    parts = [
        "# Results",
        f"Produced by {produced_by}. Every number and figure below comes "
        "from that run; re-run it to reproduce them (episodes are seeded).",
        "## The paper's experiments, policy by policy",
        "Each cell: how the episode ended, the largest |y| [m], time spent beyond the "
        "planner's 1.75 m bound and the smallest accurate clearance to an obstacle [m].",
        comparison_table(metrics),
        "## Every episode",
        "Columns are documented in the README; `cost` is the closed-loop paper cost "
        "(sum of stage costs times dt, GA-MPC's weights for every policy).",
        markdown_table(metrics),
        "## Figures",
        *(f"### {caption}\n\n![{caption}]({path})" for caption, path in figures.items()),
        "## Discussion",
        discussion.strip(),
        *extra_sections,
    ]
    return "\n\n".join(parts) + "\n"


def readme_block(metrics: Sequence[dict], figure: str, produced_by: str) -> str:
    """The README's results block: one traffic figure and the comparison table of ``metrics``."""
    return "\n\n".join([
        README_START,
        f"![GA-MPC in the traffic scenario]({figure})",
        f"Results of {produced_by} (details, figures and discussion in "
        "[docs/results.md](docs/results.md)):",
        comparison_table(metrics),
        README_END,
    ])


def replace_readme_block(readme: str, block: str) -> str:
    """The README text with its results block replaced (ValueError if the markers are gone)."""
    pattern = re.compile(re.escape(README_START) + ".*?" + re.escape(README_END), re.S)
    if not pattern.search(readme):
        raise ValueError(f"README has no {README_START} ... {README_END} block")
    return pattern.sub(lambda _: block, readme, count=1)


def write_results_doc(path: Path, text: str) -> Path:
    """Write the document, creating its folder."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path
