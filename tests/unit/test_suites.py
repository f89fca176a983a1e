"""Benchmark suites: disjoint held-out seeds, episodes as env options, named errors."""

from __future__ import annotations

import pytest

from ga_drive_env.scenarios import SCENARIO_NAMES, get_scenario
from ga_drive_env.suites import (
    Suite,
    check_disjoint,
    get_suite,
    suites,
)


def test_the_held_out_suite_shares_no_road_or_scenario_seed_with_training():
    train, test = get_suite("urban-train"), get_suite("urban-test")
    assert test.held_out and not train.held_out
    assert not set(train.road_seeds[-2000:]) & set(test.road_seeds)  # ranges: check the ends
    assert train.road_seeds.stop <= test.road_seeds.start
    assert train.scenario_seeds.stop <= test.scenario_seeds.start
    overlapping = Suite("leaky", 1, "", "procedural", size=10, road_seed_start=test.road_seeds[5])
    with pytest.raises(ValueError, match="'urban-test' is held out but shares road_seeds"):
        check_disjoint([test, overlapping])


def test_episodes_are_procedural_roads_with_random_scenarios_in_seed_order():
    test = get_suite("urban-test")
    first, second = test.episodes(2)
    assert first.env_kwargs["track"] == f"procedural:{test.road_seed_start}"
    assert second.env_kwargs["track"] == f"procedural:{test.road_seed_start + 1}"
    assert (first.seed, second.seed) == (test.scenario_seed_start, test.scenario_seed_start + 1)
    assert first.env_kwargs["scenario"] == "random"
    assert first.env_kwargs["distance"] == test.route_m


def test_the_paper_suite_is_every_paper_experiment():
    paper = get_suite("paper")
    expected = sum(len(get_scenario(n).v_refs) * len(get_scenario(n).mus)
                   for n in SCENARIO_NAMES)
    assert len(paper) == expected
    assert {e.env_kwargs["scenario"] for e in paper.episodes()} == set(SCENARIO_NAMES)
    assert all(e.seed == 0 for e in paper.episodes())


def test_bad_requests_name_the_range():
    test = get_suite("urban-test")
    with pytest.raises(ValueError, match=r"episodes of suite 'urban-test' must be in \[1, 1000\]"):
        test.episodes(1001)
    with pytest.raises(ValueError, match="suite must be one of"):
        get_suite("urban")
    assert set(suites()) == {"urban-train", "urban-test", "paper"}
