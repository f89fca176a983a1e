"""GA-MPC with the online friction estimate on the friction scenario (issue #15, planner side).

Seed 0 of the evaluation's own episodes; the three-seed table is in docs/adaptive.md.
"""

import math

import gymnasium as gym
import numpy as np
import pytest

from ga_drive_env import ENV_ID
from planners.context import PolicyContext
from planners.estimation import settling_time
from planners.evaluation.episode import EpisodeResult, EpisodeSpec, run_episode
from planners.registry import make_policy

pytestmark = pytest.mark.slow

BOUND = 1.75
"""The planner's lateral bound on the CoG, |b_yl| = b_yh [m]."""


def drive(policy: str, mu: float) -> EpisodeResult:
    spec = EpisodeSpec(policy, "friction", 8.0, mu, 0)
    env = gym.make(ENV_ID, **spec.env_kwargs())
    try:
        return run_episode(env, make_policy(policy, PolicyContext.from_env(env)), 0, spec=spec,
                           record_plans=False)
    finally:
        env.close()


def settles(result: EpisodeResult) -> float:
    d = result.diagnostics
    return settling_time(result.t[:-1], d["mu_hat"], d["mu_loaded"] > 0, result.spec.mu)


@pytest.mark.parametrize("mu", [0.2, 0.3])
def test_low_friction_lap_stays_within_the_bounds_and_the_estimate_settles(mu):
    r = drive("ga-mpc-adaptive", mu)
    assert r.termination == "lap_complete"
    assert r.metrics["max_abs_y_m"] < BOUND
    assert settles(r) < 3.0


def test_dry_lap_is_at_most_5_percent_slower_than_ga_mpc():
    adaptive, plain = drive("ga-mpc-adaptive", 0.7), drive("ga-mpc", 0.7)
    assert adaptive.termination == "lap_complete" and adaptive.metrics["max_abs_y_m"] < BOUND
    assert adaptive.metrics["lap_time_s"] <= 1.05 * plain.metrics["lap_time_s"]
    assert settles(adaptive) < 3.0
    assert np.all(np.abs(adaptive.diagnostics["mu_hat"] - 0.7) < 0.05)
    assert not math.isnan(plain.metrics["lap_time_s"])
