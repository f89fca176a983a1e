"""Suite runs end to end: ga-drive-evaluate --suite, its refusals, and make_benchmark."""

from __future__ import annotations

import csv
import re

import pytest

from planners.cli.evaluate import main as evaluate
from scripts.make_benchmark import README_END, README_START
from scripts.make_benchmark import main as make_benchmark

POLICIES = ["pure-pursuit", "pure-pursuit:lookahead_time=1.2"]


def test_a_suite_run_pairs_every_policy_on_the_same_episodes(tmp_path, capsys):
    argv = ["--suite", "urban-test", "--episodes", "2", "--policy", *POLICIES, "--workers", "2",
            "--out", str(tmp_path), "--run-name", "suite", "--quiet"]
    assert evaluate(argv) == 0
    printed = capsys.readouterr().out
    assert "Paired against pure-pursuit" in printed
    with (tmp_path / "suite" / "metrics.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["episode"], r["policy"]) for r in rows] == [
        ("0", POLICIES[0]), ("0", POLICIES[1]), ("1", POLICIES[0]), ("1", POLICIES[1])]
    assert {r["suite"] for r in rows} == {"urban-test"}
    # the same episode index is the same road, layout and drawn v_ref for both policies
    for a, b in (rows[:2], rows[2:]):
        assert (a["road"], a["layout"], a["v_ref"]) == (b["road"], b["layout"], b["v_ref"])
    assert rows[0]["road"] != rows[2]["road"]
    summary = (tmp_path / "suite" / "summary.md").read_text()
    assert "| urban-test | pure-pursuit | 2 |" in summary


@pytest.mark.parametrize("argv, message", [
    (["--suite", "urban-test", "--scenario", "lap"], "--scenario do not apply to --suite"),
    (["--episodes", "3"], "--episodes needs a suite"),
    (["--suite", "urban-test", "--episodes", "1001"],
     r"--episodes: episodes of suite 'urban-test' must be in \[1, 1000\], got 1001"),
    (["--suite", "nope"], "invalid choice: 'nope'"),
])
def test_bad_suite_options_exit_2_naming_the_option(argv, message, capsys, tmp_path):
    with pytest.raises(SystemExit) as stop:
        evaluate([*argv, "--out", str(tmp_path)])
    assert stop.value.code == 2
    assert re.search(message, capsys.readouterr().err)
    assert not any(tmp_path.iterdir())


def test_make_benchmark_writes_the_document_and_the_readme_block(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n\n{README_START}\nold\n{README_END}\n\nrest\n")
    docs = tmp_path / "docs"
    argv = ["--docs", str(docs), "--readme", str(readme), "--suite", "urban-test",
            "--episodes", "2", "--policy", "pure-pursuit", "--workers", "2"]
    assert make_benchmark(argv) == 0
    text = (docs / "benchmark.md").read_text()
    assert "| urban-test | pure-pursuit | 2 |" in text
    front = readme.read_text()
    assert front.startswith("intro") and front.endswith("rest\n") and "old" not in front
    assert "| pure-pursuit |" in front
    # --rebuild writes the same document from the rows alone
    before = text
    (docs / "benchmark.md").unlink()
    assert make_benchmark(["--docs", str(docs), "--readme", str(readme), "--rebuild"]) == 0
    assert (docs / "benchmark.md").read_text() == before
