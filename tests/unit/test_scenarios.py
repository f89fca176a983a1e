"""The scenario data: one JSON entry per scenario, every key checked, names from the data."""

import json
from importlib import resources

import pytest

from ga_drive_env import SCENARIO_NAMES
from ga_drive_env.scenarios import (
    OBSTACLE_KEYS,
    SCENARIO_KEYS,
    get_scenario,
    load_scenarios,
    scenarios,
)
from planners.evaluation.plots import SCENARIO_FIGURES
from planners.evaluation.report import paper_outcome


def entry(**changes):
    """A valid scenario entry with one parked car, with ``changes`` applied (None deletes)."""
    out = {"description": "test", "paper_outcome": "passes", "v_refs": [4.0, 8.0],
           "default_v_ref": 8.0, "mus": [0.3, 0.7], "start_s": 5.0,
           "obstacles": [{"name": "car", "s": 50.0, "y": -1.3, "why": "in the way"}]}
    out.update(changes)
    return {k: v for k, v in out.items() if v is not None}


def write(tmp_path, data):
    path = tmp_path / "scenarios.json"
    path.write_text(json.dumps(data))
    return path


def test_loads_a_scenario_file_written_here(tmp_path):
    path = write(tmp_path, {"_doc": "a note", "park": entry(
        paper_outcome_by_mu={"0.3": "slides"}, figures=["parked_speeds"])})
    spec = load_scenarios(path)["park"]
    assert spec.name == "park" and spec.start_s == 5.0 and spec.v_refs == (4.0, 8.0)
    (car,) = spec.obstacles
    assert (car.name, car.s, car.y, car.v_s, car.a) == ("car", 50.0, -1.3, 0.0, 2.0)
    assert spec.paper_outcome_at(0.3) == "slides"
    assert spec.paper_outcome_at(0.7) == "passes"
    assert spec.figures == ("parked_speeds",)
    assert spec.default_mu == 0.7


def test_names_come_from_the_data_in_file_order(tmp_path):
    path = write(tmp_path, {"zeta": entry(), "_doc": "skipped", "alpha": entry()})
    assert tuple(load_scenarios(path)) == ("zeta", "alpha")
    shipped = resources.files("ga_drive_env").joinpath("data/scenarios.json").read_text()
    names = tuple(k for k in json.loads(shipped) if not k.startswith("_"))
    assert SCENARIO_NAMES == names == tuple(scenarios())


def test_misspelt_scenario_key_raises_naming_scenario_key_and_allowed_keys(tmp_path):
    path = write(tmp_path, {"park": entry(default_vref=8.0)})
    with pytest.raises(ValueError, match="'park'.*'default_vref'") as err:
        load_scenarios(path)
    assert all(key in str(err.value) for key in SCENARIO_KEYS)


def test_misspelt_obstacle_key_raises_and_why_is_allowed(tmp_path):
    path = write(tmp_path, {"park": entry(obstacles=[
        {"name": "car", "s": 50.0, "y": -1.3, "why": "ok"},
        {"name": "van", "s": 80.0, "y": 1.3, "vs": 2.0}])})
    with pytest.raises(ValueError, match="'park', obstacle 1.*'vs'") as err:
        load_scenarios(path)
    assert all(key in str(err.value) for key in OBSTACLE_KEYS)


@pytest.mark.parametrize("missing", ["paper_outcome", "obstacles", "mus"])
def test_missing_scenario_key_raises(tmp_path, missing):
    path = write(tmp_path, {"park": entry(**{missing: None})})
    with pytest.raises(ValueError, match=f"'park'.*missing key '{missing}'"):
        load_scenarios(path)


def test_outcome_override_at_a_friction_the_scenario_does_not_run_raises(tmp_path):
    path = write(tmp_path, {"park": entry(paper_outcome_by_mu={"0.5": "slides"})})
    with pytest.raises(ValueError, match="paper_outcome_by_mu.*0.5"):
        load_scenarios(path)


@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_every_shipped_scenario_has_a_paper_outcome_and_known_figures(name):
    spec = get_scenario(name)
    assert spec.paper_outcome and all(spec.paper_outcome_at(mu) for mu in spec.mus)
    assert set(spec.figures) <= set(SCENARIO_FIGURES)


def test_shipped_paper_outcomes_are_the_papers():
    # sec:res of the paper, as the results documents quote it
    assert paper_outcome("lap", 0.7) == "completes, |y| < 1.75 m"
    assert paper_outcome("friction", 0.2) == "loses stability"
    assert paper_outcome("friction", 0.3) == "violates the road bounds"
    assert paper_outcome("friction", 0.5) == "completes within bounds"
    assert paper_outcome("parked", 0.7) == "passes, no collision, |y| within bounds"
    assert paper_outcome("traffic", 0.7) == "no collision with A, B, C"
