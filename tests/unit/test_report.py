"""Markdown tables of the results: one cell per column, whatever the text holds."""

from planners.evaluation.report import SUMMARY_COLUMNS, markdown_table, md_row, paper_outcome


def cells(line):
    """Cells of a Markdown row, splitting on unescaped pipes only."""
    parts, cell, prev = [], "", ""
    for ch in line.strip()[1:-1]:
        if ch == "|" and prev != "\\":
            parts.append(cell)
            cell = ""
        else:
            cell += ch
        prev = ch
    return parts + [cell]


def test_pipes_inside_cells_are_escaped():
    row = md_row(["lap", paper_outcome("lap", 0.7), "max|y|"])
    assert len(cells(row)) == 3
    assert "\\|y\\|" in row


def test_summary_table_has_as_many_cells_as_columns():
    metrics = {k: 1.0 for k, _, _ in SUMMARY_COLUMNS}
    metrics.update(policy="ga-mpc", scenario="lap", completed=True, termination="lap_complete")
    header, rule, row = markdown_table([metrics]).splitlines()
    assert len(cells(header)) == len(cells(row)) == len(SUMMARY_COLUMNS) == rule.count("---")
