"""The adaptive planners (planners.adaptive): same plans when frozen, estimate in diagnostics."""

import gymnasium as gym
import numpy as np
import pytest
from conftest import TableTrack, circle_table, step_info

from ga_drive_env import ENV_ID
from ga_drive_env.state import IX_DELTA, IX_VX, IX_VY, NX
from planners.adaptive import (
    GaMpcAdaptiveConfig,
    GaMpcAdaptivePolicy,
    MppiAdaptiveConfig,
    MppiAdaptivePolicy,
)
from planners.context import PolicyContext
from planners.evaluation.episode import EpisodeSpec, run_episode
from planners.evaluation.plots import signals_vs_s
from planners.ga_mpc import GAConfig, GaMpcPolicy
from planners.mppi import MPPIConfig, MppiPolicy
from planners.registry import make_policy, policy_config

SMALL_GA = {"n_pop": 20, "n_gen": 3}
SMALL_MPPI = {"n_samples": 60}


@pytest.fixture(scope="module")
def env():
    env = gym.make(ENV_ID, scenario="friction", mu=0.3)
    yield env
    env.close()


def drive(env, policy, n_steps, seed=0):
    """Actions and planned states of ``n_steps`` steps from the start."""
    obs, info = env.reset(seed=seed)
    policy.reset(seed=seed)
    actions, plans = [], []
    for _ in range(n_steps):
        action = policy.act(obs, info)
        actions.append(action)
        plans.append(policy.last_plan.states)
        obs, _, terminated, truncated, info = env.step(action)
        assert not (terminated or truncated)
    return np.array(actions), np.array(plans)


@pytest.mark.parametrize(("plain", "adaptive", "options"), [
    (lambda ctx: GaMpcPolicy(ctx, GAConfig(**SMALL_GA)),
     lambda ctx: GaMpcAdaptivePolicy(ctx, GaMpcAdaptiveConfig(freeze_estimate=True, **SMALL_GA)),
     SMALL_GA),
    (lambda ctx: MppiPolicy(ctx, MPPIConfig(**SMALL_MPPI)),
     lambda ctx: MppiAdaptivePolicy(ctx, MppiAdaptiveConfig(freeze_estimate=True, **SMALL_MPPI)),
     SMALL_MPPI),
])
def test_frozen_estimate_gives_exactly_the_plain_planners_plans(env, plain, adaptive, options):
    ctx = PolicyContext.from_env(env)
    a_plain, p_plain = drive(env, plain(ctx), 40)
    a_adapt, p_adapt = drive(env, adaptive(ctx), 40)
    np.testing.assert_array_equal(a_adapt, a_plain)
    np.testing.assert_array_equal(p_adapt, p_plain)


def test_set_friction_changes_the_model_and_the_nominal_restores_it():
    ctx = PolicyContext(track=TableTrack(circle_table(20.0)))
    x = np.zeros(NX)
    x[IX_VX], x[IX_VY], x[IX_DELTA] = 9.0, -0.3, 0.15
    info = step_info(x)
    policy = GaMpcPolicy(ctx, GAConfig(**SMALL_GA))

    def plan(mu):
        policy.reset(seed=1)
        policy.set_friction(mu)
        policy.act(np.zeros(1), info)
        return policy.last_plan.states

    nominal = plan(0.7)
    wet = plan(0.3)
    assert not np.allclose(wet, nominal)
    np.testing.assert_array_equal(plan(0.7), nominal)


def test_estimate_is_in_the_diagnostics_and_the_plan_stats(env):
    ctx = PolicyContext.from_env(env)
    policy = GaMpcAdaptivePolicy(ctx, GaMpcAdaptiveConfig(**SMALL_GA))
    assert policy.diagnostics()["mu_hat"] == 0.7
    obs, info = env.reset(seed=0)
    policy.reset(seed=0)
    policy.act(obs, info)
    stats = policy.last_plan.stats
    assert stats["mu_hat"] == 0.7 and stats["mu_std"] == pytest.approx(0.3)
    assert "best_cost" in stats and policy.stats["mu_updates"] == 0.0
    assert set(policy.diagnostics()) == {"mu_hat", "mu_std", "mu_loaded", "mu_updates"}


def test_registry_builds_both_with_planner_and_estimator_options(env):
    ctx = PolicyContext.from_env(env)
    ga = make_policy("ga-mpc-adaptive:n_pop=30,load_gate=0.3,freeze_estimate=true", ctx)
    assert isinstance(ga, GaMpcAdaptivePolicy)
    assert ga.config.n_pop == 30 and ga.estimator.config.load_gate == 0.3
    assert ga.estimator.config.freeze_estimate
    mppi = make_policy("mppi-adaptive", ctx, n_samples=50, mu_drift=0.1)
    assert isinstance(mppi, MppiAdaptivePolicy)
    assert mppi.config.n_samples == 50 and mppi.estimator.config.mu_drift == 0.1
    with pytest.raises(ValueError, match="GaMpcAdaptiveConfig.load_gate"):
        policy_config("ga-mpc-adaptive:load_gate=2.0")
    with pytest.raises(ValueError, match="GAConfig.n_pop"):
        policy_config("ga-mpc-adaptive:n_pop=3")


def test_closed_loop_estimate_settles_in_the_first_turn_and_is_recorded(urban_lap):
    spec = EpisodeSpec("ga-mpc-adaptive", "friction", 8.0, 0.3, 0, time_limit=20.0)
    env = gym.make(ENV_ID, **spec.env_kwargs())
    try:
        policy = GaMpcAdaptivePolicy(PolicyContext.from_env(env))
        result = run_episode(env, policy, 0, spec=spec, record_plans=False)
    finally:
        env.close()
    d = result.diagnostics
    n = len(result.inputs)
    assert set(d) == {"mu_hat", "mu_std", "mu_loaded", "mu_updates"}
    assert all(v.shape == (n,) for v in d.values())
    loaded = d["mu_loaded"] > 0
    assert loaded.any() and d["mu_hat"][0] == 0.7
    first = int(np.argmax(loaded))
    assert abs(d["mu_hat"][first + 20] - 0.3) < 0.05  # 1 s after the tyres were first loaded
    assert abs(d["mu_hat"][-1] - 0.3) < 0.05
    fig = signals_vs_s([result], urban_lap)
    assert len(fig.axes) == 5 and fig.axes[-1].get_ylabel() == "mu [-]"
    texts = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "plant mu" in texts and any(t.startswith("friction estimate") for t in texts)
    result.diagnostics = {}
    assert len(signals_vs_s([result], urban_lap).axes) == 4
