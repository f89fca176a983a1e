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
