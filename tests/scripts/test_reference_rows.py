"""The reference episodes give, cell for cell, the rows in tests/data (docs/reproducibility.md).

A difference here means that a change moved the numbers (then rewrite the file with
``python -m scripts.make_reference`` and say so), or that this machine or its libraries take
other code paths than the ones that made the file (compare its ``.json`` with
``planners.evaluation.provenance.provenance()``).
"""

import pytest

from planners.evaluation.metrics import METRIC_COLUMNS
from scripts.make_reference import (
    DEFAULT_OUT,
    REFERENCE_COLUMNS,
    REFERENCE_EPISODES,
    TIMING_METRICS,
    read_reference,
    reference_row,
)

REFERENCE_ROWS = read_reference(DEFAULT_OUT)


def test_the_file_holds_one_row_per_episode_and_every_metric_but_timing():
    assert set(TIMING_METRICS) < set(METRIC_COLUMNS)
    assert [tuple(row) for row in REFERENCE_ROWS] == [REFERENCE_COLUMNS] * len(REFERENCE_EPISODES)
    for row, spec in zip(REFERENCE_ROWS, REFERENCE_EPISODES, strict=True):
        assert (row["policy"], row["scenario"], row["seed"]) == (spec.policy, spec.scenario,
                                                                 str(spec.seed))


@pytest.mark.slow
@pytest.mark.parametrize("index", range(len(REFERENCE_EPISODES)),
                         ids=[f"{s.policy}-{s.scenario}-seed{s.seed}" for s in REFERENCE_EPISODES])
def test_a_reference_episode_repeats_its_row_exactly(index):
    row = reference_row(REFERENCE_EPISODES[index])
    expected = REFERENCE_ROWS[index]
    differing = {k: (expected[k], row[k]) for k in REFERENCE_COLUMNS if row[k] != expected[k]}
    assert not differing, f"(file, now) of the metrics that moved: {differing}"
