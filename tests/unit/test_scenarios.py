"""The scenario data: one JSON entry per scenario, every key checked, names from the data."""

import json
from importlib import resources

import numpy as np
import pytest

from ga_drive_env import SCENARIO_NAMES
from ga_drive_env.scenarios import (
    OBSTACLE_KEYS,
    SAMPLED_SCENARIO_NAMES,
    SCENARIO_KEYS,
    TRAINING_SCENARIO_NAMES,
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
    data = {k: v for k, v in json.loads(shipped).items() if not k.startswith("_")}
    assert tuple(scenarios()) == tuple(data)
    assert SCENARIO_NAMES == tuple(k for k, v in data.items()
                                   if not (v.get("training_only") or v.get("sampled")))
    assert TRAINING_SCENARIO_NAMES == tuple(k for k, v in data.items() if v.get("training_only"))
    assert SAMPLED_SCENARIO_NAMES == ("random",)


def test_the_evaluation_scenarios_are_the_five_and_course_is_for_training_only():
    assert SCENARIO_NAMES == ("lap", "friction", "parked", "traffic", "wet_patch")
    assert TRAINING_SCENARIO_NAMES == ("course",)
    course = get_scenario("course")
    assert course.training_only and not get_scenario("lap").training_only
    assert [(o.name, o.s, o.y, o.v_s) for o in course.obstacles] == [
        ("parked 1", 60.0, -1.3, 0.0), ("slow right", 100.0, -1.3, 3.0),
        ("parked 2", 160.0, 1.3, 0.0), ("parked 3", 220.0, -1.3, 0.0),
        ("slow left", 270.0, 1.3, 2.0), ("parked 4", 320.0, 1.3, 0.0),
        ("parked 5", 390.0, -1.3, 0.0)]


def test_the_course_env_is_the_lap_with_the_course_obstacles():
    import gymnasium as gym

    from ga_drive_env import ENV_ID

    course = gym.make(ENV_ID, scenario="course", randomize=True)
    lap = gym.make(ENV_ID, scenario="lap", randomize=True,
                   obstacles=get_scenario("course").obstacles)
    a, _ = course.reset(seed=3)
    b, _ = lap.reset(seed=3)
    np.testing.assert_array_equal(a, b)
    action = np.array([0.2, 0.5], np.float32)
    for _ in range(5):
        a, *_ = course.step(action)
        b, *_ = lap.step(action)
    np.testing.assert_array_equal(a, b)


def test_training_only_must_be_a_bool(tmp_path):
    path = write(tmp_path, {"park": entry(training_only="yes")})
    with pytest.raises(TypeError, match="training_only"):
        load_scenarios(path)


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
