"""Friction along the road: the profile, its kernel, its checks and the plant using it."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import ga_drive_env  # noqa: F401
from ga_drive_env.friction import FrictionPatch, FrictionProfile
from ga_drive_env.kernels.friction import friction_at
from ga_drive_env.scenarios import get_scenario

WET = FrictionProfile(base=0.7, patches=(FrictionPatch(100.0, 140.0, 0.3),), transition=4.0)


@pytest.mark.parametrize("s, mu", [
    (0.0, 0.7), (97.9, 0.7), (98.0, 0.7), (100.0, 0.5), (102.0, 0.3), (120.0, 0.3),
    (138.0, 0.3), (140.0, 0.5), (142.0, 0.7), (300.0, 0.7), (450.0 + 120.0, 0.3)])
def test_profile_gives_the_friction_at_each_s_with_linear_ramps(s, mu):
    s_b, mu_b = WET.breakpoints()
    assert friction_at(0.7, s_b, mu_b, 450.0, s) == pytest.approx(mu, abs=1e-12)
    if s < 450.0:
        assert WET.at(s) == pytest.approx(mu, abs=1e-12)


def test_a_uniform_road_has_no_breakpoints_and_returns_the_base_exactly():
    s_b, mu_b = FrictionProfile(base=0.42).breakpoints()
    assert s_b.size == 0 and friction_at(0.42, s_b, mu_b, 450.0, 123.4) == 0.42


@pytest.mark.parametrize("make, message", [
    (lambda: FrictionPatch(50.0, 40.0, 0.3), "FrictionPatch.s_end"),
    (lambda: FrictionPatch(-1.0, 40.0, 0.3), "FrictionPatch.s_start"),
    (lambda: FrictionPatch(10.0, 40.0, 0.0), "FrictionPatch.mu"),
    (lambda: FrictionProfile(base=3.0), "FrictionProfile.base"),
    (lambda: FrictionProfile(transition=0.0), "FrictionProfile.transition"),
    (lambda: FrictionProfile(patches=((10.0, 40.0, 0.3),)), "FrictionProfile.patches"),
    (lambda: FrictionProfile(patches=(FrictionPatch(10.0, 40.0, 0.3),
                                      FrictionPatch(39.0, 60.0, 0.5))), "overlap"),
    (lambda: FrictionProfile(patches=(FrictionPatch(0.5, 40.0, 0.3),)), "before s = 0"),
    (lambda: FrictionProfile(patches=(FrictionPatch(10.0, 11.0, 0.3),)), "shorter"),
])
def test_bad_profiles_raise_named_errors(make, message):
    with pytest.raises((TypeError, ValueError), match=message):
        make()


def test_a_patch_beyond_the_lap_is_refused_by_the_env():
    beyond = FrictionProfile(patches=(FrictionPatch(440.0, 460.0, 0.3),))
    with pytest.raises(ValueError, match="beyond the lap"):
        gym.make("GaDrive/UrbanLap-v0", mu=beyond)


def test_wet_patch_scenario_has_its_profile_and_a_number_sets_the_dry_friction():
    spec = get_scenario("wet_patch")
    assert spec.friction is not None and spec.friction.base == 0.7
    assert [p.mu for p in spec.friction.patches] == [0.3, 0.3]
    env = gym.make("GaDrive/UrbanLap-v0", scenario="wet_patch").unwrapped
    assert env.world.n_breaks[0] == 8 and env.world.mu_base[0] == env.mu == 0.7
    same = gym.make("GaDrive/UrbanLap-v0", scenario="wet_patch", mu=0.7).unwrapped
    # as the evaluation passes it
    np.testing.assert_array_equal(same.world.mu_values, env.world.mu_values)
    drier = gym.make("GaDrive/UrbanLap-v0", scenario="wet_patch", mu=0.9).unwrapped
    assert drier.mu == 0.9 and drier.friction.patches == spec.friction.patches
    uniform = gym.make("GaDrive/UrbanLap-v0", scenario="wet_patch",
                       mu=FrictionProfile(base=0.5)).unwrapped
    assert uniform.world.n_breaks[0] == 0 and uniform.world.mu_base[0] == uniform.mu == 0.5


def _drive(env, steps):
    env.reset(seed=0)
    for _ in range(steps):
        obs, *_ = env.step(np.array([1.0, 0.3], np.float32))
    return env.unwrapped.cars.states[0].copy()


def test_the_plant_slides_more_on_the_patch_and_not_before_it():
    dry = gym.make("GaDrive/UrbanLap-v0", mu=0.7, time_limit=60.0)
    wet_everywhere = gym.make("GaDrive/UrbanLap-v0", mu=0.3, time_limit=60.0)
    patch_far = gym.make("GaDrive/UrbanLap-v0", mu=FrictionProfile(
        patches=(FrictionPatch(300.0, 340.0, 0.3),)), time_limit=60.0)
    patch_here = gym.make("GaDrive/UrbanLap-v0", mu=FrictionProfile(
        patches=(FrictionPatch(2.0, 340.0, 0.3),), transition=2.0), time_limit=60.0)
    # full steering from s = 0: a patch far ahead changes nothing, bit for bit
    np.testing.assert_array_equal(_drive(patch_far, 10), _drive(dry, 10))
    # entering a wet patch 1-3 m after the start: between the dry and the all-wet road
    here, wet, dry_state = _drive(patch_here, 20), _drive(wet_everywhere, 20), _drive(dry, 20)
    assert abs(wet[5]) < abs(here[5]) < abs(dry_state[5])  # yaw rate: the tyres saturate


def test_parse_patches_and_its_errors():
    from ga_drive_env.friction import parse_patches

    assert parse_patches("200-235=0.3, 345-380=0.25") == (
        FrictionPatch(200.0, 235.0, 0.3), FrictionPatch(345.0, 380.0, 0.25))
    for bad in ("200-235", "200=0.3", "a-b=0.3", "240-235=0.3"):
        with pytest.raises(ValueError, match="S_START-S_END=MU"):
            parse_patches(bad)


def test_mu_profile_on_the_command_line_reaches_the_plant(tmp_path, capsys):
    from planners.cli import evaluate

    common = ["--policy", "pure-pursuit", "--scenario", "lap", "--v-ref", "8",
              "--time-limit", "20", "--out", str(tmp_path), "--quiet"]
    assert evaluate.main([*common, "--run-name", "dry"]) == 0
    assert evaluate.main([*common, "--run-name", "wet", "--mu-profile", "120-160=0.2"]) == 0
    import json

    dry = json.loads((tmp_path / "dry" / "metrics.json").read_text())[0]
    wet = json.loads((tmp_path / "wet" / "metrics.json").read_text())[0]
    assert wet["mu"] == dry["mu"] == 0.7  # the column is the friction away from the patches
    assert dry["termination"] == "time_limit" and wet["termination"] == "off_road"  # turn 1
    with pytest.raises(SystemExit) as exc:
        evaluate.main([*common, "--run-name", "bad", "--mu-profile", "440-470=0.3"])
    assert exc.value.code == 2 and "--mu-profile" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()


def test_top_view_draws_the_episode_s_friction_patches():
    from planners.evaluation.episode import EpisodeSpec
    from planners.evaluation.plots import friction_patches

    scenario = EpisodeSpec("pure-pursuit", "wet_patch", 8.0, 0.7, 0)
    assert friction_patches(scenario) == get_scenario("wet_patch").friction.patches
    own = EpisodeSpec("pure-pursuit", "wet_patch", 8.0, 0.7, 0,
                      friction_patches=(FrictionPatch(10.0, 20.0, 0.2),))
    assert friction_patches(own) == (FrictionPatch(10.0, 20.0, 0.2),)
    assert friction_patches(EpisodeSpec("pure-pursuit", "lap", 8.0, 0.7, 0)) == ()


def test_an_episode_s_plant_friction_is_the_env_s():
    from planners.evaluation.episode import EpisodeSpec

    cases = [EpisodeSpec("ga-mpc", "wet_patch", 8.0, 0.7, 0),
             EpisodeSpec("ga-mpc", "wet_patch", 8.0, 0.9, 0),
             EpisodeSpec("ga-mpc", "lap", 8.0, 0.4, 0,
                         friction_patches=(FrictionPatch(180.0, 330.0, 0.3),)),
             EpisodeSpec("ga-mpc", "friction", 8.0, 0.3, 0)]
    s = np.linspace(0.0, 449.0, 1000)
    for spec in cases:
        env = gym.make("GaDrive/UrbanLap-v0", **spec.env_kwargs()).unwrapped
        np.testing.assert_array_equal(spec.plant_friction().at(s), env.friction.at(s))
    wet, drier, own, uniform = (spec.plant_friction().at([100.0, 217.0]) for spec in cases)
    assert list(wet) == [0.7, 0.3] and list(drier) == [0.9, 0.3]
    assert list(own) == [0.4, 0.3] and list(uniform) == [0.3, 0.3]


def test_road_friction_reads_each_cars_own_profile_from_the_world():
    from ga_drive_env.friction import write_friction
    from ga_drive_env.kernels.episode import make_world
    from ga_drive_env.kernels.friction import road_friction

    world = make_world(2, 0, 8)
    write_friction(FrictionProfile(base=0.6), world, 0)
    write_friction(WET, world, 1)
    s_b, mu_b = WET.breakpoints()
    for s in (10.0, 0.5 * (s_b[1] + s_b[2]), 0.5 * (s_b[0] + s_b[1]), 449.0):
        assert road_friction(world, 0, 450.0, s) == 0.6
        assert road_friction(world, 1, 450.0, s) == friction_at(WET.base, s_b, mu_b, 450.0, s)
    assert road_friction(world, 1, 450.0, 0.5 * (s_b[1] + s_b[2]) + 450.0) == WET.patches[0].mu
