"""An oncoming car (v_s < 0): env motion across s = 0, the planners' prediction, the names."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from ga_drive_env import ENV_ID
from ga_drive_env.kernels.obstacles import IO_S, IO_VS, IO_Y
from ga_drive_env.obstacles import EllipseObstacle
from planners.context import PolicyContext
from planners.evaluation.episode import run_episode
from planners.ga_mpc import GAConfig
from planners.problem import PlanningProblem
from planners.registry import make_policy

# far enough left to pass the ego driving on the centreline without contact
ONCOMING = EllipseObstacle(s=3.0, y=2.5, v_s=-6.0, name="oncoming")
PARKED = EllipseObstacle(s=60.0, y=-1.3, name="parked")


def oncoming_env(time_limit: float = 1.0):
    return gym.make(ENV_ID, scenario="parked", obstacles=(PARKED, ONCOMING), v_ref=8.0,
                    time_limit=time_limit)


def test_env_moves_an_oncoming_car_backwards_across_s_zero():
    env = oncoming_env()
    _, info = env.reset(seed=0)
    length = env.unwrapped.track.length
    for _ in range(20):  # 1 s: 6 m back, from s = 3 m to s = L - 3 m
        _, _, _, _, info = env.step(np.zeros(2))
    s = info["obstacles"][1, IO_S]
    np.testing.assert_allclose(s, length - 3.0, atol=1e-9)
    assert info["obstacles"][1, IO_VS] == -6.0 and info["obstacles"][1, IO_Y] == 2.5
    assert info["clearances"][1] > 1.0  # behind the ego now, not on top of it


def test_planner_prediction_of_an_oncoming_car_is_the_env_motion():
    env = oncoming_env()
    _, info = env.reset(seed=0)
    problem = PlanningProblem.from_context(PolicyContext.from_env(env), GAConfig())
    predicted = problem.predictions(info["obstacles"])
    steps = round(problem.dt / env.unwrapped.dt * 5)  # 5 horizon steps = 0.6 s = 12 env steps
    for _ in range(steps):
        _, _, _, _, info = env.step(np.zeros(2))
    np.testing.assert_allclose(predicted[5], info["obstacles"], atol=1e-9)
    length = env.unwrapped.track.length
    np.testing.assert_allclose(predicted[5, 1, IO_S], length + 3.0 - 6.0 * 0.6, atol=1e-9)


def test_episode_names_the_envs_own_obstacles_not_its_scenarios():
    env = oncoming_env(time_limit=0.1)
    policy = make_policy("pure-pursuit", PolicyContext.from_env(env))
    result = run_episode(env, policy, seed=0)
    assert result.obstacle_names == ("parked", "oncoming")
    assert result.obstacles.shape[1] == 2


def test_study_times_the_oncoming_car_to_the_parked_car():
    from scripts.oncoming_study import PARKED_S, MeetingCase

    parked, oncoming = MeetingCase(offset=-2.0, v_oncoming=6.0, v_ref=8.0).obstacles()
    meet = PARKED_S / 8.0 - 2.0  # the ego would reach the parked car at 7.5 s
    assert parked.s == PARKED_S and parked.y < 0.0 < oncoming.y and oncoming.v_s == -6.0
    assert oncoming.s + oncoming.v_s * meet == PARKED_S
    with pytest.raises(ValueError, match="MeetingCase.offset"):
        MeetingCase(offset=-8.0, v_oncoming=6.0)
    with pytest.raises(ValueError, match="v_oncoming"):
        MeetingCase(offset=0.0, v_oncoming=-6.0)
