"""GA-MPC in closed loop on the paper's scenarios that fit the suite's budget (issue #3).

Each episode is the evaluation script's own (:func:`planners.evaluation.episode.run_episode`), seed
0, planner and plant at the scenario's defaults; the slower ones (``lap`` and ``parked`` at
4 m/s, the friction sweep) run in ``scripts/make_results.py`` and ``docs/results.md``.
"""

import gymnasium as gym
import pytest

from ga_drive_env import ENV_ID
from planners.context import PolicyContext
from planners.evaluation.episode import EpisodeSpec, run_episode
from planners.ga_mpc import GaMpcPolicy

pytestmark = pytest.mark.slow

BOUND = 1.75
"""The planner's lateral bound on the CoG, |b_yl| = b_yh [m]."""


def drive(scenario: str, v_ref: float, mu: float = 0.7) -> dict:
    spec = EpisodeSpec("ga-mpc", scenario, v_ref, mu, 0)
    env = gym.make(ENV_ID, **spec.env_kwargs())
    policy = GaMpcPolicy(PolicyContext.from_env(env))
    return run_episode(env, policy, 0, spec=spec, record_plans=False).metrics


@pytest.mark.parametrize("v_ref", [12.0, 18.0])
def test_parked_car_is_passed_within_the_bounds(v_ref):
    m = drive("parked", v_ref)
    assert m["completed"] and m["termination"] == "lap_complete"
    assert not m["collided"] and m["min_clearance_m"] > 0.0
    assert m["max_abs_y_m"] < BOUND and m["time_beyond_bound_s"] == 0.0


def test_traffic_is_passed_without_collision():
    m = drive("traffic", 8.0)
    assert m["completed"] and not m["collided"] and m["min_clearance_m"] > 0.0
    assert m["max_abs_y_m"] < BOUND


def test_lower_plant_friction_down_to_0_4_stays_within_the_bounds():
    m = drive("friction", 8.0, mu=0.4)
    assert m["completed"] and m["max_abs_y_m"] < BOUND
