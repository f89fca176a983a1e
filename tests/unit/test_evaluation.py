"""planners.evaluation.episode: the sweep's episodes, what one episode records, seeding."""

from __future__ import annotations

import itertools
import math

import gymnasium as gym
import numpy as np
import pytest

from ga_drive_env import ENV_ID
from ga_drive_env.friction import FrictionPatch
from ga_drive_env.scenarios import get_scenario
from ga_drive_env.state import IX_VX, NU, NX
from planners.context import PolicyContext
from planners.errors import ConfigError
from planners.evaluation.episode import (
    EpisodeSpec,
    EvalConfig,
    evaluate,
    run_episode,
    run_spec,
)
from planners.registry import make_policy

SHORT = 1.0
"""Episode time limit of the recorded episodes [s]: 20 control periods of 0.05 s."""


# --- EvalConfig -> episodes ----------------------------------------------------------------

def test_episodes_are_the_cross_product_in_a_fixed_order():
    cfg = EvalConfig(policies=("pure-pursuit", "ga-mpc"), scenarios=("lap", "parked"),
                     v_refs=(4.0, 8.0), mus=(0.5, 0.7), seeds=(0, 1, 2), track="urban_lap",
                     time_limit=3.0)
    expected = [EpisodeSpec(policy, scenario, v, mu, seed, "urban_lap", 3.0)
                for scenario, policy, v, mu, seed in itertools.product(
                    ("lap", "parked"), ("pure-pursuit", "ga-mpc"), (4.0, 8.0), (0.5, 0.7),
                    (0, 1, 2))]
    assert cfg.episodes() == expected  # scenario outermost, seed innermost
    assert len(expected) == 2 * 2 * 2 * 2 * 3


def test_unset_speeds_and_frictions_are_each_scenarios_own():
    cfg = EvalConfig(policies=("pure-pursuit",), scenarios=("parked", "friction"), v_refs=None,
                     mus=None, seeds=(0, 1))
    episodes = cfg.episodes()
    for name in ("parked", "friction"):
        spec = get_scenario(name)
        mine = [(e.v_ref, e.mu, e.seed) for e in episodes if e.scenario == name]
        assert mine == list(itertools.product(spec.v_refs, spec.mus, (0, 1)))
    assert [e.scenario for e in episodes] == sorted(
        (e.scenario for e in episodes), key=("parked", "friction").index)


def test_given_speeds_apply_to_every_scenario():
    episodes = EvalConfig(scenarios=("parked", "lap"), v_refs=(6.0,), mus=(0.7,)).episodes()
    assert [(e.scenario, e.v_ref, e.mu) for e in episodes] == [("parked", 6.0, 0.7),
                                                              ("lap", 6.0, 0.7)]


@pytest.mark.parametrize(("changes", "field", "refused"), [
    ({"policies": ()}, "policies", False),
    ({"policies": ("ga-mpcc",)}, "policies", True),
    ({"scenarios": ("highway",)}, "scenarios", True),
    ({"workers": 0}, "workers", False),
    ({"v_refs": ()}, "v_refs", False),
    ({"v_refs": (-1.0,)}, "v_refs", False),
    ({"v_refs": (math.nan,)}, "v_refs", False),
    ({"v_refs": (50.0,)}, "v_refs", True),  # the env's V_REF_MAX
    ({"mus": (math.inf,)}, "mus", False),
    ({"mus": (0.0,)}, "mus", True),  # the env's (0, 2]
    ({"seeds": (-1,)}, "seeds", False),
    ({"seeds": (2**32,)}, "seeds", False),
    ({"time_limit": 0.0}, "time_limit", False),
    ({"track": "nowhere.csv"}, "track", True),
    ({"friction_patches": (FrictionPatch(900.0, 950.0, 0.3),)}, "friction_patches", True),
])
def test_invalid_eval_config_raises_naming_the_field(changes, field, refused):
    with pytest.raises(ConfigError, match=rf"^EvalConfig\.{field}[ :]") as exc:
        EvalConfig(**changes)
    assert (exc.value.owner, exc.value.field, exc.value.refused) == ("EvalConfig", field, refused)
    assert exc.value.named("--x") == ("--x: " if refused else "--x ") + exc.value.problem


def test_a_scenario_laid_out_on_the_urban_lap_is_refused_on_another_track(tmp_path):
    angle = np.linspace(0.0, 2.0 * np.pi, 400, endpoint=False)
    path = tmp_path / "oval.csv"
    np.savetxt(path, np.column_stack((60 * np.cos(angle), 40 * np.sin(angle))), delimiter=",")
    with pytest.raises(ConfigError, match=r"^EvalConfig\.scenarios: .*'traffic' places") as exc:
        EvalConfig(scenarios=("lap", "traffic"), track=str(path))
    assert exc.value.refused
    EvalConfig(scenarios=("lap", "friction"), track=str(path))
    EvalConfig(scenarios=("wet_patch",), track=str(path),
               friction_patches=(FrictionPatch(20.0, 40.0, 0.3),))


# --- one episode ---------------------------------------------------------------------------

def traffic_env(time_limit: float = SHORT):
    return gym.make(ENV_ID, scenario="traffic", time_limit=time_limit)


def test_run_episode_records_aligned_arrays_of_every_step():
    env = traffic_env()
    policy = make_policy("ga-mpc", PolicyContext.from_env(env))
    result = run_episode(env, policy, seed=0)
    n = 20  # 1 s at 20 Hz, then the time limit
    k = len(get_scenario("traffic").obstacles)
    assert result.termination == "time_limit"
    assert result.t.shape == (n + 1,)
    np.testing.assert_allclose(np.diff(result.t), env.unwrapped.dt)
    assert result.t[0] == 0.0
    assert result.states.shape == (n + 1, NX) and result.inputs.shape == (n, NU)
    assert result.obstacles.shape == (n + 1, k, 7) and result.clearances.shape == (n + 1, k)
    assert result.plan_times.shape == (n,) and result.stage_costs.shape == (n,)
    assert len(result.plans) == n
    assert all(p.shape == (policy.last_plan.states.shape[0], NX) for p in result.plans)
    assert np.all(result.plan_times > 0.0)
    assert result.obstacle_names == tuple(o.name for o in get_scenario("traffic").obstacles)
    assert result.metrics["policy"] == "GaMpcPolicy" and result.metrics["seed"] == 0


def test_run_episode_records_what_the_env_returned_step_by_step():
    """A hand-written loop with the same (deterministic) policy sees the same states,
    inputs and gaps, in the same order: nothing skipped, nothing shifted by one."""
    env = traffic_env()
    context = PolicyContext.from_env(env)
    result = run_episode(env, make_policy("pure-pursuit", context), seed=3)
    policy = make_policy("pure-pursuit", context)
    obs, info = env.reset(seed=3)
    policy.reset(seed=3)
    states, inputs, gaps, costs = [info["state"]], [], [info["clearances"]], []
    while True:
        obs, _, terminated, truncated, info = env.step(policy.act(obs, info))
        states.append(info["state"])
        inputs.append(info["input"])
        gaps.append(info["clearances"])
        costs.append(info["stage_cost"])
        if terminated or truncated:
            break
    np.testing.assert_array_equal(result.states, states)
    np.testing.assert_array_equal(result.inputs, inputs)
    np.testing.assert_array_equal(result.clearances, gaps)
    np.testing.assert_array_equal(result.stage_costs, costs)
    assert result.termination == info["termination"]
    assert result.plans == [None] * len(inputs)  # pure pursuit shows no plan


def test_plans_are_dropped_when_not_recorded():
    spec = EpisodeSpec("ga-mpc", "lap", 8.0, 0.7, 0, time_limit=0.25)
    result = run_spec(spec, record_plans=False)
    assert len(result.plans) == 5 and all(p is None for p in result.plans)
    assert result.spec == spec and result.metrics["policy"] == "ga-mpc"


def test_same_seed_gives_the_same_episode_and_another_seed_another():
    spec = EpisodeSpec("ga-mpc", "traffic", 8.0, 0.7, 4, time_limit=SHORT)
    a, b = run_spec(spec), run_spec(spec)
    for name in ("t", "states", "inputs", "obstacles", "clearances", "stage_costs"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    for pa, pb in zip(a.plans, b.plans, strict=True):
        np.testing.assert_array_equal(pa, pb)
    c = run_spec(EpisodeSpec("ga-mpc", "traffic", 8.0, 0.7, 5, time_limit=SHORT))
    assert not np.array_equal(a.inputs, c.inputs)  # the GA draws from its seed


def test_evaluate_runs_the_episodes_in_their_order():
    cfg = EvalConfig(policies=("pure-pursuit",), scenarios=("parked",), v_refs=(4.0, 8.0),
                     mus=(0.7,), seeds=(0, 1), time_limit=0.5)
    results = evaluate(cfg, progress=False)
    assert [r.spec for r in results] == cfg.episodes()
    for r in results:
        assert r.states[0, IX_VX] == pytest.approx(r.spec.v_ref)  # starts at its own v_ref
        assert len(r.inputs) == 10
