"""Writing an evaluation's results: metrics JSON/CSV, a Markdown summary, the config."""

from __future__ import annotations

import csv
import json
import math
import re
import statistics
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path

from ga_drive_env.scenarios import get_scenario
from planners.evaluation.episode import EpisodeResult, EvalConfig
from planners.evaluation.metrics import METRICS, Metric
from planners.evaluation.provenance import record_options_error

PORTABLE_NAME = re.compile(r"[A-Za-z0-9._-]+")
"""A run folder's or a written file's name: letters, digits, ``-``, ``_`` and ``.`` only, so
that it means the same on every file system and needs no quoting in any shell."""


def portable(text: str) -> str:
    """``text`` as a :data:`PORTABLE_NAME`: each run of other characters becomes one ``-``."""
    return re.sub(r"[^A-Za-z0-9._-]+", "-", text)


def summary_columns(table: Sequence[Metric] = METRICS) -> tuple[tuple[str, str, str], ...]:
    """(metric key, column header, format) of the metrics of ``table`` that have a header."""
    return tuple((m.name, m.header, m.fmt) for m in table if m.header is not None)


SUMMARY_COLUMNS = summary_columns()
"""(metric key, column header, format) of the summary table, from :data:`METRICS`."""


def _json_value(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None if math.isnan(value) else ("inf" if value > 0 else "-inf")
    return value


def csv_row(row: dict) -> dict:
    """``row`` as metrics.csv writes it: a missing value is an empty cell, inf stays ``inf``.

    Missing is NaN in an episode's metrics and None in metrics.json; CSV readers (pandas,
    spreadsheets) read an empty cell as missing.
    """
    return {k: "" if v is None or (isinstance(v, float) and math.isnan(v)) else v
            for k, v in row.items()}


def format_cell(value, fmt: str) -> str:
    """A table cell: formatted number, 'yes'/'no' for flags, '-' for NaN, 'inf' for inf."""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float) and not math.isfinite(value):
        return "-" if math.isnan(value) else "inf"
    return fmt.format(value)


def md_row(cells: Sequence[str]) -> str:
    """One Markdown table row; a ``|`` inside a cell (as in ``max|y|``) is escaped."""
    return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"


def markdown_table(rows: Sequence[dict], columns=SUMMARY_COLUMNS) -> str:
    """A GitHub Markdown table of ``rows`` with the given (key, header, format) columns."""
    lines = [md_row([h for _, h, _ in columns]), "|" + "|".join("---" for _ in columns) + "|"]
    for row in rows:
        lines.append(md_row([format_cell(row[k], f) for k, _, f in columns]))
    return "\n".join(lines)


def metric_rows(results: Sequence[EpisodeResult]) -> list[dict]:
    """The episodes' metric rows as metrics.json holds them, with per-obstacle clearances."""
    rows = []
    for r in results:
        row = {k: _json_value(v) for k, v in r.metrics.items()}
        row["min_clearance_per_obstacle_m"] = {
            name or f"obstacle_{i}": _json_value(float(r.clearances[:, i].min()))
            for i, name in enumerate(r.obstacle_names)}
        rows.append(row)
    return rows


def write_metric_rows(rows: Sequence[dict], out_dir: Path,
                      table: Sequence[Metric] = METRICS) -> list[Path]:
    """metrics.json (``rows`` as :func:`metric_rows` makes them) and metrics.csv.

    The CSV has one column per metric of ``table``, in its order.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    json_path = out_dir / "metrics.json"
    json_path.write_text(json.dumps(list(rows), indent=2))
    csv_path = out_dir / "metrics.csv"
    with csv_path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=[m.name for m in table], extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow(csv_row(row))
    return [json_path, csv_path]


def write_metrics(results: Sequence[EpisodeResult], out_dir: Path,
                  table: Sequence[Metric] = METRICS) -> list[Path]:
    """metrics.json and metrics.csv of ``results`` (:func:`write_metric_rows`)."""
    return write_metric_rows(metric_rows(results), out_dir, table)


def merge_rows(old: Sequence[dict], new: Sequence[dict]) -> list[dict]:
    """``old`` with the rows of ``new`` in place of those of the same episode, others appended.

    An episode is its (policy, scenario, v_ref, mu, seed); rows of another track are other
    episodes too.
    """
    def key(row):
        return tuple(row[k] for k in ("policy", "scenario", "track", "v_ref", "mu", "seed"))

    fresh = {key(r): r for r in new}
    merged = [fresh.pop(key(r), r) for r in old]
    return merged + [r for r in new if key(r) in fresh]


class MetricsAppender:
    """Appends each finished episode's row to a metrics CSV as it comes (``on_result``).

    The file is started afresh with the header of ``table``; each row is flushed at once, so
    an interrupted or killed run keeps the episodes it finished (in finishing order;
    :func:`write_metrics` rewrites the file in sweep order at the end).
    """

    def __init__(self, path: Path, table: Sequence[Metric] = METRICS) -> None:
        self.path = path
        self.fields = [m.name for m in table]
        with path.open("w", newline="") as fh:
            csv.DictWriter(fh, fieldnames=self.fields).writeheader()

    def __call__(self, index: int, result: EpisodeResult) -> None:
        """Append the row of ``result`` (``index``: its place in the sweep, unused)."""
        with self.path.open("a", newline="") as fh:
            csv.DictWriter(fh, fieldnames=self.fields, extrasaction="ignore").writerow(
                csv_row(result.metrics))


def read_metrics(path: Path) -> list[dict]:
    """The metric rows of a metrics.json (:func:`write_metrics`), infinities restored."""
    def value(v):
        if v is None:
            return math.nan
        return float(v) if v in ("inf", "-inf") else v

    return [{k: value(v) for k, v in row.items()} for row in json.loads(path.read_text())]


def write_summary(rows: Sequence[dict], out_dir: Path, title: str) -> Path:
    """summary.md: the summary table of every episode's metric row."""
    path = out_dir / "summary.md"
    path.write_text(f"# {title}\n\n{markdown_table(rows)}\n")
    return path


def write_config(config: EvalConfig, out_dir: Path) -> Path:
    """config.json: the full evaluation configuration."""
    path = out_dir / "config.json"
    path.write_text(json.dumps(asdict(config), indent=2, default=str))
    return path


def write_gif(frames: Sequence, path: Path, fps: float) -> Path:
    """An animated GIF of rgb frames (Pillow, a matplotlib dependency)."""
    from PIL import Image

    images = [Image.fromarray(f) for f in frames]
    images[0].save(path, save_all=True, append_images=images[1:], loop=0,
                   duration=int(round(1000 / fps)))
    return path


def paper_outcome(scenario: str, mu: float) -> str:
    """The paper's outcome for a scenario at a plant friction (from the scenario data)."""
    return get_scenario(scenario).paper_outcome_at(mu)


def outcome_text(m: dict) -> str:
    """A short verdict of one episode: completion or termination, max |y|, clearance."""
    verdict = "completes" if m["completed"] else m["termination"].replace("_", " ")
    parts = [verdict, f"max abs y {m['max_abs_y_m']:.2f}"]
    if m["time_beyond_bound_s"] > 0:
        parts.append(f"{m['time_beyond_bound_s']:.1f} s beyond 1.75")
    if math.isfinite(m["min_clearance_m"]):
        parts.append(f"clear {m['min_clearance_m']:.2f}")
    return ", ".join(parts)


def comparison_table(metrics: Sequence[dict]) -> str:
    """Markdown: one row per (scenario, v_ref, mu), the paper's outcome and each policy's.

    Args:
        metrics: the episodes' metric rows (:attr:`EpisodeResult.metrics`).
    """
    policies = list(dict.fromkeys(m["policy"] for m in metrics))
    rows: dict[tuple, dict[str, list[dict]]] = {}
    for m in metrics:
        key = (m["scenario"], m["v_ref"], m["mu"])
        rows.setdefault(key, {}).setdefault(m["policy"], []).append(m)
    lines = [md_row(["scenario", "v_ref", "mu", "paper", *policies]),
             "|---|---|---|---|" + "---|" * len(policies)]
    for (scenario, v_ref, mu), by_policy in rows.items():
        cells = []
        for policy in policies:
            runs = by_policy.get(policy, [])
            cells.append("<br>".join(outcome_text(m) for m in runs) if runs else "-")
        lines.append(md_row([scenario, f"{v_ref:g}", f"{mu:g}", paper_outcome(scenario, mu),
                             *cells]))
    return "\n".join(lines)


def clean_lap(m: dict) -> bool:
    """Whether an episode completed its lap without contact and never beyond the 1.75 m bound."""
    return bool(m["completed"]) and not m["collided"] and m["time_beyond_bound_s"] == 0


def success_table(metrics: Sequence[dict]) -> str:
    """Markdown: one row per policy, its clean laps per scenario and its median cost.

    A cell is ``k/n``: ``k`` of the policy's ``n`` episodes of the scenario are clean laps
    (:func:`clean_lap`); the last column is the median closed-loop cost of all its episodes.

    Args:
        metrics: the episodes' metric rows (:attr:`EpisodeResult.metrics`).
    """
    policies = list(dict.fromkeys(m["policy"] for m in metrics))
    scenarios = list(dict.fromkeys(m["scenario"] for m in metrics))
    lines = [md_row(["policy", *scenarios, "median cost"]),
             "|---|" + "---|" * (len(scenarios) + 1)]
    for policy in policies:
        own = [m for m in metrics if m["policy"] == policy]
        cells = []
        for scenario in scenarios:
            runs = [m for m in own if m["scenario"] == scenario]
            cells.append(f"{sum(map(clean_lap, runs))}/{len(runs)}" if runs else "-")
        cost = statistics.median(m["closed_loop_cost"] for m in own)
        lines.append(md_row([policy, *cells, f"{cost:.1f}"]))
    return "\n".join(lines)


def replace_block(text: str, start: str, end: str, block: str) -> str:
    """``text`` with its ``start`` ... ``end`` block replaced by ``block``.

    ``block`` repeats the markers; ValueError naming them if they are gone from ``text``.
    """
    pattern = re.compile(re.escape(start) + ".*?" + re.escape(end), re.S)
    if not pattern.search(text):
        raise ValueError(f"no {start} ... {end} block to replace")
    return pattern.sub(lambda _: block, text, count=1)


def write_document(path: Path, text: str) -> Path:
    """Write a generated document, creating its folder."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def study_record(data_dir: Path, rebuild: bool, add: bool, policies
                 ) -> tuple[Path, dict | None, list[dict] | None]:
    """A study's run record ``data_dir/run.json``: its path, record and rows.

    With ``rebuild`` the record and the rows (``metrics.json``) to write the documents from;
    otherwise None and None (the run makes them).

    Raises:
        ValueError: the options do not fit (``provenance.record_options_error``).
    """
    run_path = data_dir / "run.json"
    error = record_options_error(rebuild, add, policies, run_path)
    if error:
        raise ValueError(error)
    if not rebuild:
        return run_path, None, None
    return run_path, json.loads(run_path.read_text()), read_metrics(data_dir / "metrics.json")
