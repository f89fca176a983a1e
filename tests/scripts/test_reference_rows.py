"""The reference episodes give, cell for cell, the rows in tests/data (docs/reproducibility.md).

A difference here means that a change moved the numbers (then rewrite the file with
``python -m scripts.make_reference`` and say so), or that this machine or its libraries take
other code paths than the ones that made the file (compare its ``.json`` with
``planners.evaluation.provenance.provenance()``). The episodes run in a process of their own,
as the command does: MKL's reproducible mode, which the PPO policy sets, holds only in a
process that has not used MKL before (another test's training has).
"""

import subprocess
import sys
from pathlib import Path

import pytest
from conftest import needs_extra

from planners.evaluation.metrics import METRIC_COLUMNS, TIMING_COLUMNS
from scripts.make_reference import (
    DEFAULT_OUT,
    REFERENCE_COLUMNS,
    REFERENCE_EPISODES,
    read_reference,
)

REFERENCE_ROWS = read_reference(DEFAULT_OUT)
ROOT = Path(__file__).resolve().parents[2]


def test_the_file_holds_one_row_per_episode_and_every_metric_but_timing():
    assert set(TIMING_COLUMNS) < set(METRIC_COLUMNS)
    assert [tuple(row) for row in REFERENCE_ROWS] == [REFERENCE_COLUMNS] * len(REFERENCE_EPISODES)
    for row, spec in zip(REFERENCE_ROWS, REFERENCE_EPISODES, strict=True):
        assert (row["policy"], row["scenario"], row["seed"]) == (spec.policy, spec.scenario,
                                                                 str(spec.seed))


@pytest.mark.slow
@needs_extra("rl")  # one of the episodes is the shipped PPO's
def test_the_reference_episodes_repeat_their_rows_exactly(tmp_path):
    out = tmp_path / "rows.csv"
    subprocess.run([sys.executable, "-m", "scripts.make_reference", "--out", str(out)],
                   cwd=ROOT, check=True, capture_output=True)
    moved = {}
    for expected, row in zip(REFERENCE_ROWS, read_reference(out), strict=True):
        cells = {k: (expected[k], row[k]) for k in REFERENCE_COLUMNS if row[k] != expected[k]}
        if cells:
            moved[f"{row['policy']} {row['scenario']} seed {row['seed']}"] = cells
    assert not moved, f"(file, now) of the metrics that moved: {moved}"
