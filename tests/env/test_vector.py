"""The batched env: Gymnasium's VectorEnv contract and bit-identity with the single env."""

from __future__ import annotations

import ast
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import ga_drive_env  # noqa: F401  (registers the env)
from ga_drive_env import vector
from ga_drive_env.traffic import TrafficConfig
from ga_drive_env.vector import UrbanLapVectorEnv

ENV_ID = "GaDrive/UrbanLap-v0"
CARS = (
    {"scenario": "traffic"},
    {"scenario": "parked", "mu": 0.4, "randomize": True},
    {"scenario": "lap", "randomize": True, "v_ref_range": (3.0, 10.0)},
    {"scenario": "wet_patch", "randomize": True},
)
SHORT = 6.0
"""Time limit [s] that makes episodes end (and autoreset) inside a few hundred steps."""


def make_vec(**kwargs) -> UrbanLapVectorEnv:
    return gym.make_vec(ENV_ID, num_envs=len(CARS), vectorization_mode="vector_entry_point",
                        per_env=CARS, time_limit=SHORT, **kwargs)


def same_info(single: dict, batched: dict) -> bool:
    arrays = ("state", "obstacles", "clearances", "input")
    scalars = ("v_ref", "time", "progress", "min_clearance", "stage_cost", "termination")
    return (all(np.array_equal(np.asarray(single[k]), batched[k]) for k in arrays)
            and all(single[k] == batched[k] for k in scalars)
            and single["reward_terms"] == batched["reward_terms"])


RANDOM_CARS = (
    {"scenario": "random"},
    {"scenario": "random", "traffic": TrafficConfig(parked=(2, 3), oncoming=(1, 1))},
    {"scenario": "random", "v_ref": 5.0, "mu": 0.5},
    {"scenario": "lap"},
)
"""Sampled scenarios: each reset draws a layout of its own size (and friction, v_ref)."""


def assert_cars_are_single_envs(cars, seed: int, **shared) -> None:
    """Every car of a batch of ``cars`` steps as a single env, across autoresets."""
    venv = gym.make_vec(ENV_ID, num_envs=len(cars), vectorization_mode="vector_entry_point",
                        per_env=cars, time_limit=SHORT, **shared)
    singles = [gym.make(ENV_ID, time_limit=SHORT, **shared, **car) for car in cars]
    rng = np.random.default_rng(seed)
    obs, _ = venv.reset(seed=seed)
    for i, env in enumerate(singles):
        assert np.array_equal(env.reset(seed=seed + i)[0], obs[i])
    pending = [False] * len(cars)
    resets = 0
    for _ in range(500):
        actions = rng.uniform(-1.0, 1.0, (len(cars), 2)).astype(np.float32)
        obs, rewards, terminated, truncated, info = venv.step(actions)
        sub = venv.sub_infos(info, range(len(cars)))
        for i, env in enumerate(singles):
            if pending[i]:  # NEXT_STEP: the step after an end is the reset
                o, s_info = env.reset()
                r, te, tr = 0.0, False, False
                resets += 1
            else:
                o, r, te, tr, s_info = env.step(actions[i])
            pending[i] = te or tr
            assert np.array_equal(o, obs[i])
            assert (r, te, tr) == (rewards[i], terminated[i], truncated[i])
            assert same_info(s_info, sub[i])
    assert resets >= len(cars)  # the test crossed autoresets of every car


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_each_car_is_the_single_env_bit_for_bit_across_autoresets(seed):
    assert_cars_are_single_envs(CARS, seed)


@pytest.mark.parametrize("seed", [0, 1])
def test_random_scenarios_are_the_single_env_bit_for_bit_across_autoresets(seed):
    assert_cars_are_single_envs(RANDOM_CARS, seed, distance=200.0)
    venv = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point",
                        per_env=RANDOM_CARS[:2], distance=200.0)
    venv.reset(seed=seed)
    counts = venv.unwrapped.world.n_obstacles
    assert counts[1] >= 3  # two parked cars at least and the oncoming one
    # the batch has room for the largest layout of any car; rows past a car's own are NaN
    assert venv.unwrapped.world.obstacles.shape[1] == max(
        e.traffic.max_obstacles for e in venv.unwrapped.envs)
    assert np.isnan(venv.unwrapped.world.obstacles[0, counts[0]:]).all()


def test_same_step_autoreset_returns_the_new_episode_and_the_final_one_in_info():
    venv = make_vec(autoreset_mode=AutoresetMode.SAME_STEP)
    venv.reset(seed=0)
    ended = False
    for _ in range(400):
        obs, _, terminated, truncated, info = venv.step(np.zeros((len(CARS), 2), np.float32))
        done = terminated | truncated
        if done.any():
            i = int(np.flatnonzero(done)[0])
            assert info["_final_obs"][i] and info["final_obs"][i].shape == obs[i].shape
            assert not np.array_equal(info["final_obs"][i], obs[i])
            final = info["final_info"][0]
            assert final["termination"] in ("collision", "off_road", "loss_of_control",
                                            "lap_complete", "time_limit")
            assert info["time"][i] == 0.0 and info["termination"][i] is None
            ended = True
            break
    assert ended


def test_spaces_and_checks():
    venv = make_vec()
    assert venv.observation_space.shape == (len(CARS), *venv.single_observation_space.shape)
    obs, info = venv.reset(seed=3)
    assert venv.observation_space.contains(obs)
    assert info["_state"].all() and info["state"].shape == (len(CARS), 8)
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="finite"):
        venv.step(np.full((len(CARS), 2), np.nan))


@pytest.mark.parametrize("kwargs, message", [
    ({"num_envs": 0}, "num_envs"),
    ({"num_envs": 2, "per_env": [{}]}, "per_env"),
    ({"num_envs": 2, "per_env": [{}, {"action_mode": "absolute"}]}, "action_mode"),
    ({"num_envs": 2, "per_env": [{}, {"n_preview": 3}]}, "n_preview"),
    ({"num_envs": 1, "autoreset_mode": "sometimes"}, "autoreset_mode"),
])
def test_bad_batches_are_refused_naming_the_field(kwargs, message):
    with pytest.raises(ValueError, match=message):
        UrbanLapVectorEnv(**kwargs)


def test_a_step_limit_is_the_cars_own_or_refused():
    single = gym.make(ENV_ID, scenario="lap", time_limit=SHORT)
    steps = single.spec.max_episode_steps
    assert steps == 120
    # gym.make_vec passes the spec's step limit: the cars' own is accepted, another refused
    venv = gym.make_vec(single.spec, num_envs=2, vectorization_mode="vector_entry_point")
    assert [env.max_episode_steps for env in venv.unwrapped.envs] == [steps, steps]
    with pytest.raises(ValueError, match=rf"^max_episode_steps must be None or {steps}, .*"
                       r"set time_limit \[s\] instead; got 50$"):
        gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point",
                     time_limit=SHORT, max_episode_steps=50)


def test_sub_envs_write_the_batch_in_place_and_the_batch_reads_no_private_attribute():
    venv = make_vec()
    for i, env in enumerate(venv.envs):
        for batch, own in ((venv.world, env.world), (venv.cars, env.cars)):
            for name, array in batch._asdict().items():
                assert np.shares_memory(array[i:i + 1], getattr(own, name)), name
    venv.reset(seed=4)
    for i, car in enumerate(CARS):  # a sub-env's reset lands in the batch's rows
        obs, _ = venv.envs[i].reset(seed=100 + i)
        single_obs, single_info = gym.make(ENV_ID, time_limit=SHORT, **car).reset(seed=100 + i)
        assert np.array_equal(venv.cars.observations[i], single_obs)
        assert np.array_equal(venv.cars.states[i], single_info["state"])
        k = venv.world.n_obstacles[i]
        assert np.array_equal(venv.world.obstacles[i, :k], single_info["obstacles"])
    tree = ast.parse(Path(vector.__file__).read_text())
    private = [node.attr for node in ast.walk(tree)
               if isinstance(node, ast.Attribute) and node.attr.startswith("_")
               and not (isinstance(node.value, ast.Name) and node.value.id == "self")]
    assert private == []
