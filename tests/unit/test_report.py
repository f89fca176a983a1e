"""Markdown tables of the results: one cell per column, whatever the text holds."""

import csv
import json
import math
from types import SimpleNamespace

import numpy as np

from planners.evaluation.metrics import METRIC_COLUMNS, METRICS, Metric
from planners.evaluation.report import (
    SUMMARY_COLUMNS,
    MetricsAppender,
    clean_lap,
    markdown_table,
    md_row,
    merge_rows,
    paper_outcome,
    read_metrics,
    success_table,
    summary_columns,
    write_metrics,
)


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


def result(metrics):
    """What write_metrics reads of an EpisodeResult: metrics and one obstacle's clearances."""
    return SimpleNamespace(metrics=metrics, clearances=np.array([[2.0], [0.5]]),
                           obstacle_names=("car",))


def csv_rows(path):
    with path.open() as fh:
        return list(csv.reader(fh))


def test_csv_header_is_the_metric_table(tmp_path):
    write_metrics([result({k: 1 for k in METRIC_COLUMNS})], tmp_path)
    header, row = csv_rows(tmp_path / "metrics.csv")
    assert tuple(header) == METRIC_COLUMNS == tuple(m.name for m in METRICS)
    assert row == ["1"] * len(METRICS)
    (saved,) = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["min_clearance_per_obstacle_m"] == {"car": 0.5}


def test_a_missing_value_is_an_empty_cell_in_both_csv_writers_and_nan_read_back(tmp_path):
    import pandas as pd

    metrics = ({k: 1.0 for k in METRIC_COLUMNS}
               | {"policy": "ga-mpc", "lap_time_s": math.nan, "min_clearance_m": math.inf})
    appended = tmp_path / "appended.csv"
    MetricsAppender(appended)(0, result(metrics))  # the rows of a running sweep
    write_metrics([result(metrics)], tmp_path)  # the final files
    assert appended.read_text() == (tmp_path / "metrics.csv").read_text()
    header, row = csv_rows(tmp_path / "metrics.csv")
    cell = dict(zip(header, row, strict=True))
    assert (cell["lap_time_s"], cell["min_clearance_m"]) == ("", "inf")
    (frame,) = pd.read_csv(tmp_path / "metrics.csv").to_dict("records")
    assert math.isnan(frame["lap_time_s"]) and frame["min_clearance_m"] == math.inf
    assert json.loads((tmp_path / "metrics.json").read_text())[0]["lap_time_s"] is None
    (back,) = read_metrics(tmp_path / "metrics.json")
    assert math.isnan(back["lap_time_s"]) and back["min_clearance_m"] == math.inf


def test_a_metric_added_to_the_table_appears_in_csv_and_summary(tmp_path):
    final = Metric("final_speed_mps", "m/s", "V_x at the end", "{:.2f}", "v end",
                   lambda e: 0.0)
    table = (*METRICS, final)
    metrics = {k: 1.0 for k in METRIC_COLUMNS} | {"final_speed_mps": 7.126}
    write_metrics([result(metrics)], tmp_path, table)
    header, row = csv_rows(tmp_path / "metrics.csv")
    assert header[-1] == "final_speed_mps" and row[-1] == "7.126"
    top, _, line = markdown_table([metrics], summary_columns(table)).splitlines()
    assert cells(top)[-1].strip() == "v end" and cells(line)[-1].strip() == "7.13"


def test_summary_columns_are_the_documented_ones_in_table_order():
    keys = [k for k, _, _ in SUMMARY_COLUMNS]
    assert keys == [k for k in METRIC_COLUMNS if k in keys]
    assert [h for _, h, _ in SUMMARY_COLUMNS] == [
        "policy", "scenario", "v_ref", "mu", "seed", "done", "end", "lap [s]", "v mean",
        "max|y| [m]", "t>bound [s]", "clear [m]", "a_y rms", "cost", "plan [ms]"]


def test_merge_rows_replaces_the_same_episode_and_appends_new_ones():
    def row(policy, seed, cost, track="urban_lap"):
        return {"policy": policy, "scenario": "lap", "track": track, "v_ref": 8.0, "mu": 0.7,
                "seed": seed, "closed_loop_cost": cost}

    old = [row("ga-mpc", 0, 1.0), row("nmpc", 0, 2.0), row("ga-mpc", 1, 3.0)]
    new = [row("nmpc", 1, 5.0), row("nmpc", 0, 4.0), row("nmpc", 0, 6.0, track="x.csv")]
    merged = merge_rows(old, new)
    assert [(r["policy"], r["seed"], r["closed_loop_cost"]) for r in merged] == [
        ("ga-mpc", 0, 1.0), ("nmpc", 0, 4.0), ("ga-mpc", 1, 3.0), ("nmpc", 1, 5.0),
        ("nmpc", 0, 6.0)]


def _episode(policy, scenario, completed=True, collided=False, beyond=0.0, cost=1.0):
    return {"policy": policy, "scenario": scenario, "completed": completed,
            "collided": collided, "time_beyond_bound_s": beyond, "closed_loop_cost": cost}


def test_a_clean_lap_is_completed_without_contact_and_within_the_bound():
    assert clean_lap(_episode("p", "lap"))
    assert not clean_lap(_episode("p", "lap", completed=False))
    assert not clean_lap(_episode("p", "lap", collided=True))
    assert not clean_lap(_episode("p", "lap", beyond=0.05))


def test_success_table_counts_clean_laps_per_scenario_and_the_median_cost():
    metrics = [_episode("a", "lap", cost=1.0), _episode("a", "lap", beyond=0.5, cost=9.0),
               _episode("a", "parked", collided=True, cost=4.0),
               _episode("b", "parked", cost=2.0)]
    lines = success_table(metrics).splitlines()
    assert lines[0] == "| policy | lap | parked | median cost |"
    # a: 1 of 2 laps clean, 0 of 1 parked; median of 1, 9, 4 is 4. b: no lap episode
    assert lines[2] == "| a | 1/2 | 0/1 | 4.0 |"
    assert lines[3] == "| b | - | 1/1 | 2.0 |"
