"""planners.evaluation.suite_report on small hand-made metric rows."""

import pytest

from planners.evaluation.suite_report import (
    front_table,
    lap_difference,
    outcome,
    paired_table,
    rate_table,
)


def row(policy, episode, termination="lap_complete", beyond="0.0", cost="10", speed="8",
        suite="city"):
    """A metrics.csv row as csv.DictReader gives it: strings, empty for missing."""
    done = termination == "lap_complete"
    return {"policy": policy, "suite": suite, "episode": str(episode),
            "termination": termination, "collided": str(termination == "collision"),
            "time_beyond_bound_s": beyond, "closed_loop_cost": cost,
            "lap_time_s": "61.5" if done else "", "mean_speed_mps": speed,
            "max_abs_y_m": "0.8", "min_clearance_m": "inf", "rms_lat_accel_mps2": "1.1",
            "max_steer_rate_radps": "0.3", "plan_time_mean_ms": "4.2"}


def table_cells(table):
    """The table's data lines as {header: cell} dicts."""
    lines = [[c.strip() for c in line.strip("|").split(" | ")] for line in table.splitlines()]
    header = lines[0]
    return [dict(zip(header, cells, strict=True)) for cells in lines[2:]]


@pytest.mark.parametrize("termination, beyond, expected", [
    ("lap_complete", "0.0", "success"),
    ("lap_complete", "0", "success"),
    ("lap_complete", "0.05", "out_of_bounds"),
    ("collision", "0.0", "collision"),
    ("off_road", "1.2", "off_road"),
    ("loss_of_control", "", "loss_of_control"),
    ("time_limit", "0.0", "timeout"),
])
def test_outcome(termination, beyond, expected):
    assert outcome(row("a", 0, termination, beyond)) == expected


def test_outcome_rejects_what_it_cannot_classify():
    with pytest.raises(ValueError, match="termination must be one of .*'crashed'"):
        outcome(row("a", 0, "crashed"))
    with pytest.raises(ValueError, match="time_beyond_bound_s"):
        outcome(row("a", 0, beyond=""))
    with pytest.raises(ValueError, match="'time_beyond_bound_s' must be a number"):
        outcome(row("a", 0, beyond="n/a"))


def test_rate_table_line():
    # 9 laps in bound with costs 1..9, one collision (its partial cost 999 is no lap's)
    rows = [row("ga", i, cost=str(i + 1), speed=str(7 + i % 2)) for i in range(9)]
    rows.append(row("ga", 9, "collision", cost="999", speed="20"))
    line, = table_cells(rate_table(rows))
    assert (line["suite"], line["policy"], line["N"]) == ("city", "ga", "10")
    # Wilson 9/10: centre 10.920729 / 13.841459 = 0.788985, half width 0.193136
    assert line["success [95 % CI]"] == "90.0 % [59.6, 98.2]"
    # Wilson 1/10 mirrors it: [1 - 0.982124, 1 - 0.595850]
    assert line["collision [95 % CI]"] == "10.0 % [1.8, 40.4]"
    assert line["off road [95 % CI]"] == "0.0 % [0.0, 27.8]"
    assert (line["loss of control"], line["timeout"], line["out of bounds"]) == ("0", "0", "0")
    assert line["cost, laps: mean [95 % CI]"].startswith("5.0 [")
    assert line["cost, laps: median"] == "5.0"
    # laps' speeds 7, 8, 7, 8, 7, 8, 7, 8, 7: mean 67 / 9
    assert line["v mean [m/s], laps [95 % CI]"].startswith("7.44 [")


def test_rate_table_out_of_bounds_and_no_completed_lap():
    rows = [row("ga", 0), row("ga", 1, beyond="0.4"), row("ga", 2, "time_limit"),
            row("pp", 0, "off_road"), row("pp", 1, "loss_of_control")]
    ga, pp = table_cells(rate_table(rows))
    assert ga["success [95 % CI]"].startswith("33.3 % [")
    assert (ga["timeout"], ga["out of bounds"]) == ("1", "1")
    # the out-of-bounds lap is a lap: two costs of 10
    assert ga["cost, laps: mean [95 % CI]"] == "10.0 [10.0, 10.0]"
    assert pp["success [95 % CI]"].startswith("0.0 % [0.0, ")
    assert pp["off road [95 % CI]"].startswith("50.0 % [")
    assert pp["loss of control"] == "1"
    for column in ("cost, laps: mean [95 % CI]", "cost, laps: median",
                   "v mean [m/s], laps [95 % CI]"):
        assert pp[column] == "-"


def test_rate_table_keeps_suites_apart():
    rows = [row("ga", 0, suite="city"), row("ga", 0, "collision", suite="highway")]
    city, highway = table_cells(rate_table(rows))
    assert (city["suite"], city["success [95 % CI]"][:7]) == ("city", "100.0 %")
    assert (highway["suite"], highway["success [95 % CI]"][:5]) == ("highway", "0.0 %")


def test_paired_table_pairs_common_episodes_only():
    # the reference ran episodes 0..4 (4 ended in a collision), mppi 2..6: pairs 2, 3, 4
    rows = [row("ga", i, cost="10", speed="8") for i in range(4)]
    rows += [row("ga", 4, "collision", cost="1")]
    rows += [row("mppi", 2, cost="12", speed="8.5"), row("mppi", 3, cost="12", speed="8.5"),
             row("mppi", 4, cost="50", speed="3")]
    rows += [row("mppi", i, "collision") for i in (5, 6)]
    line, = table_cells(paired_table(rows, "ga"))
    assert (line["suite"], line["policy - ga"], line["pairs"]) == ("city", "mppi", "3")
    # success 3/3 vs 2/3 on the pairs: one discordant pair, McNemar p = min(1, 2 * 1/2) = 1
    assert line["success [pp] [95 % CI]"].startswith("33.3 pp [")
    assert line["McNemar p"] == "1.000"
    # both completed episodes 2 and 3 only, each 2 dearer and 0.5 m/s faster
    assert line["both laps"] == "2"
    assert line["cost, both laps [95 % CI]"] == "2.0 [2.0, 2.0]"
    assert line["v mean [m/s], both laps [95 % CI]"] == "0.50 [0.50, 0.50]"


def test_paired_table_mcnemar_and_no_common_lap():
    # the reference succeeds on 0..5, the other fails all six: p = 2 / 2^6 = 0.031
    rows = [row("ref", i) for i in range(6)] + [row("bad", i, "off_road") for i in range(6)]
    line, = table_cells(paired_table(rows, "ref"))
    assert line["McNemar p"] == "0.031"
    assert line["success [pp] [95 % CI]"].startswith("-100.0 pp [")
    assert line["both laps"] == "0"
    assert line["cost, both laps [95 % CI]"] == "-"


def test_paired_table_does_not_pair_across_suites():
    rows = [row("ga", 0, suite="city"), row("mppi", 0, suite="highway")]
    city, = table_cells(paired_table(rows, "ga"))
    assert (city["suite"], city["pairs"], city["success [pp] [95 % CI]"]) == ("highway", "0", "-")
    assert city["McNemar p"] == "-"


def test_paired_table_rejects_bad_input():
    rows = [row("ga", 0), row("mppi", 0)]
    with pytest.raises(ValueError, match="reference_policy must be one of .*'nmpc'"):
        paired_table(rows, "nmpc")
    with pytest.raises(ValueError, match="episode 0 of suite 'city' twice"):
        paired_table(rows + [row("mppi", 0)], "ga")
    with pytest.raises(ValueError, match="'episode' must be an integer, got 'first'"):
        paired_table(rows + [row("mppi", "first")], "ga")


def test_lap_difference_is_row_minus_reference():
    pairs = [(row("a", 0, cost="7"), row("b", 0, cost="3")),
             (row("a", 1, cost="9"), row("b", 1, cost=""))]
    difference = lap_difference(pairs, "closed_loop_cost")
    assert (difference.value, difference.n) == (4.0, 1)


def test_front_table():
    rows = [row("ga", i, suite="city") for i in range(4)]
    rows += [row("ga", 0, "collision", suite="highway"), row("pp", 0, "collision", suite="city")]
    ga, pp = table_cells(front_table(rows))
    # Wilson 4/4: centre (4 + 1.920729) / 7.841459 = 0.755051, half width
    #   1.959964 * 0.979982 / 7.841459 = 0.244949: [0.510102, 1]
    assert ga["city: success [95 % CI]"] == "100 % [51, 100]"
    assert ga["city: median cost"] == "10.0"
    assert ga["highway: success [95 % CI]"] == "0 % [0, 79]"
    assert ga["highway: median cost"] == "-"
    assert (pp["highway: success [95 % CI]"], pp["highway: median cost"]) == ("-", "-")
    assert pp["city: median cost"] == "-"
