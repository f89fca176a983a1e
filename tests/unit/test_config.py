"""EnvConfig: each invalid field raises ValueError naming the field; valid edges pass."""

from __future__ import annotations

import dataclasses
import math
import re

import pytest

from ga_drive_env.config import EnvConfig

INVALID = [
    ("v_ref", -1.0), ("v_ref", math.nan), ("v_ref", math.inf),
    ("mu", 0.0), ("mu", -0.2), ("mu", 2.5), ("mu", math.nan), ("mu", math.inf),
    ("laps", 0.0), ("laps", -1.0), ("laps", math.nan), ("laps", math.inf),
    ("time_limit", 0.0), ("time_limit", -5.0), ("time_limit", math.nan),
    ("action_mode", "torque"), ("action_mode", "Rate"),
    ("n_preview", -1), ("n_obstacles_observed", -1),
    ("preview_spacing", 0.0), ("preview_spacing", -3.0),
    ("obstacle_range", 0.0), ("obstacle_range", -50.0),
]
"""(field, value) pairs outside each field's documented range."""


@pytest.mark.parametrize(("name", "value"), INVALID, ids=[f"{n}={v!r}" for n, v in INVALID])
def test_invalid_field_raises_naming_the_field_and_the_value(name, value):
    # the field may share its message with a sibling ("n_preview/n_obstacles_observed")
    with pytest.raises(ValueError, match=rf"EnvConfig\.\S*{name}") as err:
        EnvConfig(**{name: value})
    assert re.search(re.escape(repr(value)), str(err.value)), str(err.value)


@pytest.mark.parametrize("v_ref_range", [(5.0, 4.0), (-1.0, 4.0), (0.0, math.inf),
                                         (math.nan, 4.0)])
def test_invalid_v_ref_range_raises_naming_it(v_ref_range):
    with pytest.raises(ValueError, match=r"EnvConfig\.v_ref_range"):
        EnvConfig(v_ref_range=v_ref_range)


@pytest.mark.parametrize("changes", [
    {"v_ref": 0.0}, {"mu": 2.0}, {"mu": 1e-3}, {"laps": 0.05}, {"time_limit": 1e-3},
    {"v_ref_range": (4.0, 4.0)}, {"v_ref_range": (0.0, 12.0)}, {"n_preview": 0},
    {"n_obstacles_observed": 0}, {"action_mode": "absolute"}, {"v_ref": None, "mu": None},
], ids=lambda c: ",".join(f"{k}={v}" for k, v in c.items()))
def test_values_on_the_edge_of_each_range_are_accepted(changes):
    cfg = EnvConfig(**changes)
    for name, value in changes.items():
        assert getattr(cfg, name) == value


def test_defaults_are_valid_and_documented_as_such():
    cfg = EnvConfig()
    assert (cfg.scenario, cfg.v_ref, cfg.mu, cfg.action_mode) == ("lap", None, None, "rate")


def test_config_is_frozen_and_replace_validates_again():
    cfg = EnvConfig(mu=0.3)
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.mu = 0.5  # type: ignore[misc]
    assert dataclasses.replace(cfg, mu=0.5).mu == 0.5 and cfg.mu == 0.3
    with pytest.raises(ValueError, match=r"EnvConfig\.mu"):
        dataclasses.replace(cfg, mu=-0.5)


def test_unknown_keyword_fails_at_construction():
    with pytest.raises(TypeError, match="speed"):
        EnvConfig(speed=3.0)  # type: ignore[call-arg]


# --- the hardening findings: each bad option names the field, the rule and the value -------

TYPE_ERRORS = [
    ("randomize", "no"), ("randomize", 1), ("time_limit", True), ("v_ref", "8"),
    ("v_ref", True), ("n_preview", 2.5), ("n_preview", True), ("mu", "0.7"),
    ("laps", None), ("action_mode", 1), ("reward_weights", {"speed": 1.0}),
    ("track", 5), ("scenario", 3),
]


@pytest.mark.parametrize(("name", "value"), TYPE_ERRORS,
                         ids=[f"{n}={v!r}" for n, v in TYPE_ERRORS])
def test_wrong_types_name_the_field(name, value):
    with pytest.raises((TypeError, ValueError), match=rf"EnvConfig\.{name}"):
        EnvConfig(**{name: value})


@pytest.mark.parametrize(("name", "value"), [
    ("v_ref", 1e200), ("preview_spacing", 1e20), ("n_preview", 10**9),
    ("n_obstacles_observed", 10**6), ("obstacle_range", 1e12), ("laps", 1e9),
    ("time_limit", 1e12), ("reward", "fun")])
def test_values_beyond_the_caps_are_refused_before_any_allocation(name, value):
    with pytest.raises(ValueError, match=rf"EnvConfig\.{name}"):
        EnvConfig(**{name: value})


def test_a_single_obstacle_instead_of_a_sequence_names_the_field():
    from ga_drive_env.obstacles import EllipseObstacle

    with pytest.raises(TypeError, match=r"EnvConfig\.obstacles"):
        EnvConfig(obstacles=EllipseObstacle(s=10.0, y=0.0))
    with pytest.raises(TypeError, match=r"EnvConfig\.obstacles\[1\]"):
        EnvConfig(obstacles=(EllipseObstacle(s=10.0, y=0.0), "car"))


def test_infinite_reward_weight_is_refused():
    from ga_drive_env.reward import RewardWeights

    with pytest.raises(ValueError, match=r"RewardWeights\.progress"):
        RewardWeights(progress=math.inf)
