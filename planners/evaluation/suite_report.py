"""Markdown tables of a benchmark suite run, from its metric rows.

A row is one episode as ``csv.DictReader`` reads it from the run's metrics.csv: every value a
string, an empty string for a missing one (metrics.json's typed values work too, None or NaN
for missing). The columns used are ``policy``, ``suite``, ``episode`` (the same index in a
suite is the same road and traffic for every policy), ``termination``,
``time_beyond_bound_s``, ``closed_loop_cost`` and ``mean_speed_mps``.

An episode's :func:`outcome` is the one place that says what success is. The closed-loop cost
and the mean speed are compared over completed laps only: a crashed or timed-out episode's
cost and speed cover a different part of the road.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np

from ga_drive_env.info import TERMINATION_REASONS, TRUNCATION_REASONS
from planners.evaluation import stats
from planners.evaluation.report import markdown_table

OUTCOMES = ("success", "collision", "off_road", "loss_of_control", "timeout", "out_of_bounds")
"""An episode's outcome (:func:`outcome`), each episode exactly one."""

_FAILED_OUTCOME = {"collision": "collision", "off_road": "off_road",
                   "loss_of_control": "loss_of_control", "time_limit": "timeout"}
"""Outcome of each termination other than ``lap_complete``."""


def cell_value(row: dict, key: str) -> float:
    """The number in column ``key`` of ``row``; NaN for an empty cell (or None).

    Raises:
        ValueError: the column is absent or holds no number.
    """
    if key not in row:
        raise ValueError(f"metric row has no column {key!r} (columns: {sorted(row)})")
    cell = row[key]
    if cell is None or cell == "":
        return math.nan
    try:
        return float(cell)
    except ValueError:
        raise ValueError(f"column {key!r} must be a number or empty, got {cell!r}") from None


def completed(row: dict) -> bool:
    """The episode drove its lap (termination ``lap_complete``), within the bound or not."""
    return row["termination"] == "lap_complete"


def outcome(row: dict) -> str:
    """The episode's outcome, one of :data:`OUTCOMES`.

    ``success`` is a completed lap with the ego's centre of gravity never beyond the planner's
    lateral bound (``time_beyond_bound_s == 0``); a completed lap beyond it is
    ``out_of_bounds``; ``time_limit`` is ``timeout``; the other terminations (collision,
    off_road, loss_of_control) are their own outcome.

    Raises:
        ValueError: an unknown termination, or a completed lap without ``time_beyond_bound_s``.
    """
    termination = row.get("termination")
    if termination in _FAILED_OUTCOME:
        return _FAILED_OUTCOME[termination]
    if termination != "lap_complete":
        raise ValueError(f"termination must be one of {TERMINATION_REASONS + TRUNCATION_REASONS},"
                         f" got {termination!r}")
    time_beyond_s = cell_value(row, "time_beyond_bound_s")
    if math.isnan(time_beyond_s):
        raise ValueError("a completed lap needs time_beyond_bound_s, episode "
                         f"{row.get('episode')!r} of {row.get('policy')!r} has none")
    return "success" if time_beyond_s == 0 else "out_of_bounds"


def group_by(rows: Iterable[dict], key: str) -> dict[str, list[dict]]:
    """The rows by their value in column ``key``, groups in first-seen order."""
    groups: dict[str, list[dict]] = {}
    for row in rows:
        groups.setdefault(row[key], []).append(row)
    return groups


def outcome_rate(rows: Sequence[dict], name: str, confidence: float = 0.95) -> stats.Estimate:
    """The share of ``rows`` whose :func:`outcome` is ``name``, with its Wilson interval."""
    return stats.wilson_interval(sum(outcome(r) == name for r in rows), len(rows), confidence)


def lap_values(rows: Sequence[dict], key: str) -> np.ndarray:
    """Column ``key`` over the completed laps of ``rows`` (NaN where missing)."""
    return np.array([cell_value(r, key) for r in rows if completed(r)], dtype=float)


def lap_median(rows: Sequence[dict], key: str) -> float:
    """The median of column ``key`` over the completed laps with a value; NaN without any."""
    values = lap_values(rows, key)
    values = values[~np.isnan(values)]
    return float(np.median(values)) if len(values) else math.nan


def _number_text(value: float, precision: int) -> str:
    return stats.MISSING_TEXT if math.isnan(value) else f"{value:.{precision}f}"


def _table(header: Sequence[str], lines: Iterable[Sequence[str]]) -> str:
    """A Markdown table of ready-made text cells (:func:`report.markdown_table`)."""
    return markdown_table([dict(zip(header, cells, strict=True)) for cells in lines],
                          [(name, name, "{}") for name in header])


def _ci(confidence: float) -> str:
    return f"[{100 * confidence:g} % CI]"


def rate_table(rows: Sequence[dict], confidence: float = 0.95, seed: int = 0) -> str:
    """Markdown: one line per suite and policy (first-seen order), over its episodes.

    Columns: episodes N; success, collision and off-road rates [%] with Wilson intervals;
    loss-of-control, timeout and out-of-bounds counts; the closed-loop cost over completed
    laps, mean with a bootstrap interval (``seed``) and median; the mean speed [m/s] over
    completed laps with a bootstrap interval. ``-`` where a policy completed no lap.
    """
    ci = _ci(confidence)
    header = ["suite", "policy", "N", f"success {ci}", f"collision {ci}", f"off road {ci}",
              "loss of control", "timeout", "out of bounds", f"cost, laps: mean {ci}",
              "cost, laps: median", f"v mean [m/s], laps {ci}"]
    lines = []
    for suite, suite_rows in group_by(rows, "suite").items():
        for policy, episodes in group_by(suite_rows, "policy").items():
            counts = {name: sum(outcome(r) == name for r in episodes) for name in OUTCOMES}
            lines.append([
                suite, policy, str(len(episodes)),
                *(outcome_rate(episodes, name, confidence).percent()
                  for name in ("success", "collision", "off_road")),
                *(str(counts[name]) for name in ("loss_of_control", "timeout", "out_of_bounds")),
                stats.bootstrap_mean(lap_values(episodes, "closed_loop_cost"), confidence,
                               seed=seed).text(1),
                _number_text(lap_median(episodes, "closed_loop_cost"), 1),
                stats.bootstrap_mean(lap_values(episodes, "mean_speed_mps"), confidence,
                               seed=seed).text(2),
            ])
    return _table(header, lines)


def _by_episode(rows: Sequence[dict]) -> dict[int, dict]:
    """One policy's rows of one suite by episode index (the same road and traffic for all)."""
    episodes = {}
    for row in rows:
        try:
            index = int(row["episode"])
        except ValueError:
            raise ValueError(f"column 'episode' must be an integer, got {row['episode']!r}"
                             ) from None
        if index in episodes:
            raise ValueError(f"policy {row['policy']!r} has episode {index} of suite "
                             f"{row['suite']!r} twice")
        episodes[index] = row
    return episodes


def lap_difference(pairs: Sequence[tuple[dict, dict]], key: str, confidence: float = 0.95,
                   seed: int = 0) -> stats.Estimate:
    """Mean of column ``key``'s difference row - reference row over (row, reference row) pairs.

    With a bootstrap interval over the pairs (:func:`stats.paired_difference`).
    """
    values = np.array([[cell_value(r, key) for r in pair] for pair in pairs],
                      dtype=float).reshape(-1, 2)
    return stats.paired_difference(values[:, 0], values[:, 1], confidence, seed=seed)


def _p_text(p: float) -> str:
    if math.isnan(p):
        return stats.MISSING_TEXT
    return "<0.001" if p < 0.001 else f"{p:.3f}"


def paired_table(rows: Sequence[dict], reference_policy: str, confidence: float = 0.95,
                 seed: int = 0) -> str:
    """Markdown: per suite, every other policy minus ``reference_policy`` on the same episodes.

    Columns: the pairs (episodes of the suite both ran); the success-rate difference
    [percentage points] with Newcombe's paired interval and the exact McNemar p-value; on the
    episodes both completed, their number and the mean differences of the closed-loop cost and
    of the mean speed [m/s], with bootstrap intervals over those episodes (``seed``). A suite
    the reference did not run gives its policies 0 pairs and ``-``.

    Raises:
        ValueError: no row of ``reference_policy``, or a policy with an episode twice.
    """
    if not any(r["policy"] == reference_policy for r in rows):
        raise ValueError(f"reference_policy must be one of {list(group_by(rows, 'policy'))}, "
                         f"got {reference_policy!r}")
    ci = _ci(confidence)
    header = ["suite", f"policy - {reference_policy}", "pairs", f"success [pp] {ci}",
              "McNemar p", "both laps", f"cost, both laps {ci}",
              f"v mean [m/s], both laps {ci}"]
    lines = []
    for suite, suite_rows in group_by(rows, "suite").items():
        policies = group_by(suite_rows, "policy")
        reference = _by_episode(policies.pop(reference_policy, []))
        for policy, episodes in policies.items():
            own = _by_episode(episodes)
            pairs = [(own[i], reference[i]) for i in reference if i in own]
            success = np.array([outcome(r) == "success" for r, _ in pairs], dtype=bool)
            success_reference = np.array([outcome(r) == "success" for _, r in pairs], dtype=bool)
            laps = [(r, r_ref) for r, r_ref in pairs if completed(r) and completed(r_ref)]
            lines.append([
                suite, policy, str(len(pairs)),
                stats.paired_rate_difference(success, success_reference, confidence).percent(
                    unit=" pp"),
                _p_text(stats.mcnemar_exact_p(success, success_reference)),
                str(len(laps)),
                lap_difference(laps, "closed_loop_cost", confidence, seed).text(1),
                lap_difference(laps, "mean_speed_mps", confidence, seed).text(2),
            ])
    return _table(header, lines)


def front_table(rows: Sequence[dict], confidence: float = 0.95) -> str:
    """Markdown for a README front page: one line per policy, two columns per suite.

    Per suite: the success rate [%] with its Wilson interval and the median closed-loop cost
    over completed laps.

    Suites and policies in first-seen order; ``-`` where a policy did not run a suite or
    completed no lap in it.
    """
    suites = group_by(rows, "suite")
    header = ["policy"]
    for suite in suites:
        header += [f"{suite}: success {_ci(confidence)}", f"{suite}: median cost"]
    lines = []
    for policy in group_by(rows, "policy"):
        cells = [policy]
        for suite_rows in suites.values():
            episodes = [r for r in suite_rows if r["policy"] == policy]
            cells += [outcome_rate(episodes, "success", confidence).percent(0),
                      _number_text(lap_median(episodes, "closed_loop_cost"), 1)]
        lines.append(cells)
    return _table(header, lines)


CAR_KINDS = {"parked beside oncoming": "a parked car beside an oncoming one",
             "parked": "a parked car", "slow": "a slow car", "oncoming": "an oncoming car"}
"""What each name prefix of a random scenario's cars (``ga_drive_env/traffic.py``) says."""


def obstacle_kind(name: str) -> str:
    """What car an obstacle is, from its name: a random scenario's kind, else its name."""
    for prefix, kind in CAR_KINDS.items():
        if name.startswith(prefix):
            return kind
    return f"obstacle {name}" if name else "no obstacle"


def failure_category(row: dict) -> str:
    """What went wrong in a failed episode, from its row: outcome, and where or with what.

    Collisions and timeouts name the kind of the closest car (a timeout: stalled behind it);
    leaving the road, losing control and leaving the bound say whether it happened in a turn
    and whether the layout had a friction patch.
    """
    kind = outcome(row)
    if kind in ("collision", "timeout"):
        car = obstacle_kind(str(row.get("closest_obstacle", "")))
        return f"collision with {car}" if kind == "collision" else f"stalled near {car}"
    where = "in a turn" if str(row.get("end_in_turn")) == "True" else "on a straight"
    patch = "" if "patches=0" in str(row.get("layout", "")) else ", friction patch on the route"
    return f"{kind.replace('_', ' ')} {where}{patch}"


def passed_episodes(rows: Sequence[dict]) -> set[tuple[str, int]]:
    """(suite, episode) of every episode some policy of ``rows`` passed: feasible ones."""
    return {(r["suite"], int(cell_value(r, "episode"))) for r in rows
            if outcome(r) == "success"}


def failure_table(rows: Sequence[dict]) -> str:
    """Markdown: every failed episode with its category and whether another policy passed it.

    An episode some policy passed is feasible: its failures are the failing policy's. One no
    other policy passed may still be feasible (the rule of ``ga_drive_env.traffic`` lets it
    through): it is to be looked at before blaming a planner.
    """
    passed = passed_episodes(rows)
    header = ["suite", "episode", "policy", "road", "layout", "outcome", "category",
              "passed by another policy"]
    lines = []
    for r in rows:
        if outcome(r) == "success":
            continue
        episode = int(cell_value(r, "episode"))
        lines.append([r["suite"], str(episode), r["policy"], str(r.get("road", "")),
                      str(r.get("layout", "")), outcome(r), failure_category(r),
                      "yes" if (r["suite"], episode) in passed else "no"])
    return _table(header, lines) if lines else "No failures."


def suite_summary(rows: Sequence[dict], confidence: float = 0.95, seed: int = 0) -> str:
    """The Markdown of a suite run: outcomes, the paired comparison, the failures.

    The paired comparison is against the first policy, when there are several.
    """
    parts = [f"## Outcomes\n\n{rate_table(rows, confidence, seed)}"]
    policies = list(group_by(rows, "policy"))
    if len(policies) > 1:
        parts.append(f"## Paired against {policies[0]} (same episodes)\n\n"
                     f"{paired_table(rows, policies[0], confidence, seed)}")
    parts.append(f"## Failures\n\n{failure_table(rows)}")
    return "\n\n".join(parts)


def category_table(rows: Sequence[dict]) -> str:
    """Markdown: per suite and policy, the failures of each :func:`failure_category`.

    Split by whether another policy passed the episode (the layout is passable: the failure
    is the policy's) or none did.
    """
    passed = passed_episodes(rows)
    counts: dict[tuple[str, str, str], list[int]] = {}
    for r in rows:
        if outcome(r) == "success":
            continue
        key = (r["suite"], r["policy"], failure_category(r))
        tally = counts.setdefault(key, [0, 0])
        tally[0 if (r["suite"], int(cell_value(r, "episode"))) in passed else 1] += 1
    header = ["suite", "policy", "category", "another policy passed it",
              "no other policy passed it"]
    lines = [[*key, str(a), str(b)] for key, (a, b) in counts.items()]
    return _table(header, lines) if lines else "No failures."
