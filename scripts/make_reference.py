"""Reference rows: short episodes whose metrics must come out bit-identical on any x86-64 CPU.

``python -m scripts.make_reference`` runs :data:`REFERENCE_EPISODES` (one of each policy
family on the scenarios whose numbers moved between machines, 10 s of driving each) and writes
their metric rows, every metric but the timing ones as Python prints the value, to
``tests/data/reference_rows.csv`` and this machine's :func:`provenance` to
``tests/data/reference_rows.json``. ``tests/scripts/test_reference_rows.py`` runs them again
and compares every cell exactly. Rewrite the file (and say so in the commit) only when a
change is meant to change the numbers; docs/reproducibility.md says what may differ and why.
"""

from __future__ import annotations

import argparse
import csv
import json
from collections.abc import Sequence
from pathlib import Path

from planners.evaluation.episode import EpisodeSpec, run_spec
from planners.evaluation.metrics import METRIC_COLUMNS, TIMING_COLUMNS
from planners.evaluation.provenance import command_line, provenance

REFERENCE_SECONDS = 10.0
"""Simulated time of each reference episode [s]."""
REFERENCE_EPISODES = (
    EpisodeSpec("ga-mpc", "traffic", v_ref=8.0, mu=0.7, seed=0, time_limit=REFERENCE_SECONDS),
    EpisodeSpec("mppi", "traffic", v_ref=8.0, mu=0.7, seed=0, time_limit=REFERENCE_SECONDS),
    EpisodeSpec("mppi", "traffic", v_ref=8.0, mu=0.7, seed=1, time_limit=REFERENCE_SECONDS),
    EpisodeSpec("pure-pursuit", "lap", v_ref=8.0, mu=0.7, seed=0, time_limit=REFERENCE_SECONDS),
    EpisodeSpec("ppo", "parked", v_ref=8.0, mu=0.7, seed=0, time_limit=REFERENCE_SECONDS),
    EpisodeSpec("ga-mpc-adaptive", "friction", v_ref=8.0, mu=0.3, seed=0,
                time_limit=REFERENCE_SECONDS),
    EpisodeSpec("mppi-adaptive", "friction", v_ref=8.0, mu=0.3, seed=0,
                time_limit=REFERENCE_SECONDS),
)
"""The sampled episodes (their configuration columns name them in the file)."""
REFERENCE_COLUMNS = tuple(c for c in METRIC_COLUMNS if c not in TIMING_COLUMNS)
"""The file's columns, in metrics.csv's order."""
DEFAULT_OUT = Path(__file__).resolve().parent.parent / "tests" / "data" / "reference_rows.csv"
"""Where the rows go (the provenance beside it, as ``.json``)."""


def reference_row(spec: EpisodeSpec) -> dict[str, str]:
    """The episode's metrics, each as ``str()`` prints it (``repr`` for a float: every bit)."""
    metrics = run_spec(spec, record_plans=False).metrics
    return {column: str(metrics[column]) for column in REFERENCE_COLUMNS}


def write_reference(rows: Sequence[dict[str, str]], out: Path, record: dict) -> None:
    """``rows`` as CSV at ``out``, ``record`` (provenance, command) as JSON beside it."""
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=REFERENCE_COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    out.with_suffix(".json").write_text(json.dumps(record, indent=2) + "\n")


def read_reference(path: Path) -> list[dict[str, str]]:
    """The rows of a file that :func:`write_reference` wrote."""
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT,
                        help="CSV to write (default: %(default)s)")
    args = parser.parse_args(argv)
    rows = []
    for spec in REFERENCE_EPISODES:
        rows.append(reference_row(spec))
        print(f"{spec.policy} {spec.scenario} seed {spec.seed}: {rows[-1]['termination']}",
              flush=True)
    write_reference(rows, args.out, {"command": command_line("scripts.make_reference", argv),
                                     "provenance": provenance()})
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
