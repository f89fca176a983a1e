"""The random-scenario sampler: determinism, the feasibility rule, oncoming cars, the env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import ga_drive_env  # noqa: F401  (registers the env)
from ga_drive_env.friction import FrictionProfile
from ga_drive_env.obstacles import EllipseObstacle
from ga_drive_env.tracks.track import Track
from ga_drive_env.traffic import (
    CAR_A,
    CAR_B,
    Layout,
    TrafficConfig,
    infeasibility,
    sample_layout,
)

ENV_ID = "GaDrive/UrbanLap-v0"
EGO_A, EGO_B = 2.0, 0.95
ROUTE = 250.0


@pytest.fixture(scope="module")
def lap() -> Track:
    return Track.urban_lap()


def layout(*cars: EllipseObstacle, v_ref: float = 8.0) -> Layout:
    return Layout(v_ref, cars, FrictionProfile(), 1)


def car(s: float, y: float, v_s: float = 0.0, name: str = "car") -> EllipseObstacle:
    return EllipseObstacle(s=s, y=y, v_s=v_s, a=CAR_A, b=CAR_B, name=name)


DEFAULTS = TrafficConfig()


def rule(lap, *cars, v_ref=8.0, traffic=DEFAULTS):
    return infeasibility(layout(*cars, v_ref=v_ref), lap, ROUTE, traffic, EGO_A, EGO_B)


def test_the_same_seed_draws_the_same_layout(lap):
    a = sample_layout(lap, TrafficConfig(), ROUTE, np.random.default_rng(7), EGO_A, EGO_B)
    b = sample_layout(lap, TrafficConfig(), ROUTE, np.random.default_rng(7), EGO_A, EGO_B)
    c = sample_layout(lap, TrafficConfig(), ROUTE, np.random.default_rng(8), EGO_A, EGO_B)
    assert a == b
    assert a != c


def test_a_car_at_the_start_is_infeasible_either_way_round_the_lap(lap):
    assert rule(lap, car(60.0, -1.55)) is None
    assert rule(lap, car(10.0, -1.55)).startswith("start")
    assert rule(lap, car(lap.length - 10.0, -1.55)).startswith("start")  # just behind


def test_the_static_corridor_needs_the_ego_width_and_its_margins(lap):
    # the bounds are +-1.75 m: a parked car on the right leaves [0.7, 1.75] m to the CoG
    assert rule(lap, car(60.0, -1.55)) is None
    # parked on both sides at the same abscissa: no room for the CoG in between
    assert rule(lap, car(60.0, -1.55), car(61.0, 1.55)).startswith("static corridor")
    # the same two cars far enough apart along the road leave room (a slalom)
    assert rule(lap, car(60.0, -1.55), car(60.0 + 2 * CAR_A + 2 * EGO_A + 1.0, 1.55)) is None
    # the margin decides a gap exactly as wide as the ego: y = +-1.55 -> free [0.7 - m, ...]
    wide = TrafficConfig(margin=2.0)
    assert rule(lap, car(60.0, -1.55), traffic=wide).startswith("static corridor")


def test_obstacles_may_not_drive_through_each_other(lap):
    slow = car(40.0, -1.3, v_s=3.0, name="slow")
    parked = car(120.0, -1.55, name="parked")
    # the slow car reaches the parked one in 80 m / 3 m/s = 27 s < 250 m / 8 m/s + 10 s
    assert "ghosts: slow and parked" in rule(lap, slow, parked)
    # in the other lane they pass each other
    assert rule(lap, slow, car(120.0, 1.55, name="parked")) is None
    # an oncoming car in the left lane meets a slow one in the left lane head on
    oncoming = car(200.0, 1.3, v_s=-5.0, name="oncoming")
    assert "ghosts" in rule(lap, car(40.0, 1.3, v_s=3.0, name="slow"), oncoming)


def test_oncoming_cars_drive_against_the_ego_in_the_left_lane_and_meet_it_on_the_route(lap):
    traffic = TrafficConfig(parked=(0, 0), slow=(0, 0), oncoming=(1, 1), beside_parked=1.0,
                            patch_probability=0.0)
    for seed in range(20):
        drawn = sample_layout(lap, traffic, ROUTE, np.random.default_rng(seed), EGO_A, EGO_B)
        oncoming = [o for o in drawn.obstacles if o.name.startswith("oncoming")]
        beside = [o for o in drawn.obstacles if o.name.startswith("parked beside")]
        assert len(oncoming) == 1 and len(beside) == 1
        o, p = oncoming[0], beside[0]
        assert o.v_s < 0.0 and o.y > 0.0 and p.y < 0.0
        # it reaches the parked car when the ego, at v_ref from s = 0, does
        meet = p.s / drawn.v_ref
        assert o.s + o.v_s * meet == pytest.approx(p.s, abs=1e-9)
        assert traffic.start_clearance <= p.s <= ROUTE


def test_infeasible_draws_are_redrawn_and_impossible_settings_named(lap):
    crowded = TrafficConfig(parked=(12, 12), max_draws=5)
    with pytest.raises(ValueError, match="no feasible layout.*max_draws = 5"):
        sample_layout(lap, crowded, ROUTE, np.random.default_rng(0), EGO_A, EGO_B)
    rng = np.random.default_rng(3)
    drawn = sample_layout(lap, TrafficConfig(), ROUTE, rng, EGO_A, EGO_B)
    assert infeasibility(drawn, lap, ROUTE, TrafficConfig(), EGO_A, EGO_B) is None
    # every draw of many is feasible, and some of them needed redraws
    draws = [sample_layout(lap, TrafficConfig(), ROUTE, np.random.default_rng(s), EGO_A,
                           EGO_B).draws for s in range(40)]
    assert max(draws) > 1


@pytest.mark.parametrize("kwargs, message", [
    ({"parked": (3, 1)}, r"TrafficConfig.parked\[1\] must be in \[3, 16\], got 1"),
    ({"v_ref": (0.0, 5.0)}, r"TrafficConfig.v_ref\[0\] must be finite and in \(0, 40\]"),
    ({"beside_parked": 1.5}, r"TrafficConfig.beside_parked must be finite and in \[0, 1\]"),
    ({"oncoming": 2}, r"TrafficConfig.oncoming must be a \(low, high\) pair, got 2"),
])
def test_bad_settings_name_the_field(kwargs, message):
    with pytest.raises((TypeError, ValueError), match=message):
        TrafficConfig(**kwargs)


def test_the_env_draws_a_layout_per_reset_from_its_seed():
    env = gym.make(ENV_ID, scenario="random", distance=ROUTE)
    base = env.unwrapped
    env.reset(seed=11)
    first = (base.v_ref, base.obstacles, base.friction)
    env.reset(seed=12)
    assert (base.v_ref, base.obstacles, base.friction) != first
    obs, info = env.reset(seed=11)
    assert (base.v_ref, base.obstacles, base.friction) == first
    assert info["obstacles"].shape[0] == len(base.obstacles)
    assert base.time_limit == 2.0 * ROUTE / base.v_ref + 30.0
    assert base.max_episode_steps >= base.time_limit / base.dt  # the slowest v_ref's limit


def test_the_env_refuses_options_a_random_scenario_replaces():
    with pytest.raises(ValueError, match="EnvConfig.obstacles does not apply"):
        gym.make(ENV_ID, scenario="random", obstacles=(car(60.0, -1.55),))
    with pytest.raises(ValueError, match="EnvConfig.traffic only applies"):
        gym.make(ENV_ID, scenario="lap", traffic=TrafficConfig())
    with pytest.raises(ValueError, match=r"EnvConfig.distance must give a route in \[49, 450"):
        gym.make(ENV_ID, scenario="random", distance=600.0)
    with pytest.raises(ValueError, match="EnvConfig.distance replaces laps"):
        gym.make(ENV_ID, laps=2.0, distance=100.0)
