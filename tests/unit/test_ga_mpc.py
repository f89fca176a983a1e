"""GaMpcPolicy shell and GAConfig on hand-built straight and circle tracks."""

import math

import numpy as np
import pytest
from conftest import TableTrack, circle_table, step_info, straight_table

from ga_drive_env.kernels.cost import trajectory_cost
from ga_drive_env.vehicle import VehicleParams
from planners.base import Plan, SupportsPlan
from planners.cli.benchmark import time_plans
from planners.context import PolicyContext
from planners.ga_mpc import GAConfig, GaMpcPolicy, shift_ramp
from planners.problem import PlanningProblem

NO_OBSTACLES = np.zeros((0, 7))


def straight(length=1000.0, n=2001):
    return TableTrack(straight_table(length, n))


def circle(radius=30.0, n=4001):
    return TableTrack(circle_table(radius, n))


def info(state, obstacles=NO_OBSTACLES, v_ref=8.0):
    return step_info(state, obstacles, v_ref)


def policy_on(track, **kw):
    return GaMpcPolicy(PolicyContext(track=track, **kw))


@pytest.mark.parametrize(("kw", "field"), [
    ({"n_pop": 11}, "GAConfig.n_pop"),
    ({"n_gen": 0}, "GAConfig.n_gen"),
    ({"n_steps": 1}, "GAConfig.n_steps"),
    ({"model_dt": 0.05}, "GAConfig.dt"),
    ({"dt": 0.0}, "GAConfig.dt"),
    ({"mut_threshold": 1.5}, "GAConfig.mut_threshold"),
    ({"input_limits": (1.0, -5.0)}, "GAConfig.input_limits"),
])
def test_config_validation_names_the_field(kw, field):
    with pytest.raises(ValueError, match=field):
        GAConfig(**kw)


def test_the_costs_step_is_the_horizon_step():
    cfg = GAConfig(dt=0.06, model_dt=0.06, n_steps=30)
    assert cfg.n_sub == 1
    assert GAConfig().n_sub == 2
    problem = GaMpcPolicy(PolicyContext(track=straight()), cfg).problem
    assert problem.kernel.cost.dt == 0.06 and problem.dt == 0.06
    assert (problem.n_steps, problem.kernel.model_dt, problem.kernel.n_sub) == (30, 0.06, 1)
    np.testing.assert_allclose(problem.t, 0.06 * np.arange(31))


def test_problem_with_friction_changes_only_the_models_mu():
    problem = PlanningProblem.from_context(PolicyContext(track=straight()), GAConfig())
    assert problem.with_friction(0.7) is problem
    wet = problem.with_friction(0.3)
    assert wet.mu == 0.3 and problem.mu == 0.7
    assert wet.kernel.vehicle == problem.kernel.vehicle._replace(mu=0.3)
    assert wet.kernel._replace(vehicle=problem.kernel.vehicle) == problem.kernel


def test_problem_scores_the_clipped_inputs_rollout_with_the_cost_kernel():
    problem = PlanningProblem.from_context(PolicyContext(track=straight()), GAConfig())
    x0 = np.array([0.0, 0.5, 0.0, 8.0, 0.0, 0.0, 0.0, 0.0])
    inputs = np.tile([3.0, -9000.0], (problem.n_steps, 1))  # beyond both rate bounds
    predictions = problem.predictions(np.zeros((0, 7)))
    cost, states = problem.score(x0, inputs, 8.0, predictions)
    clipped = np.tile([1.0, -5000.0], (problem.n_steps, 1))
    np.testing.assert_array_equal(states, problem.rollout(x0, clipped))
    assert cost == trajectory_cost(states, clipped, 8.0, predictions, problem.kernel.track,
                                   problem.kernel.cost)
    costs = np.empty(1)
    problem.evaluate(x0, clipped[None], 8.0, predictions, costs)
    assert costs[0] == pytest.approx(cost, rel=1e-12)


def test_input_limits_may_not_exceed_the_vehicle_bounds():
    with pytest.raises(ValueError, match="input_limits"):
        GaMpcPolicy(PolicyContext(track=straight()), GAConfig(input_limits=(2.0, 5000.0)))


def test_actions_are_finite_in_bounds_and_deterministic_per_seed():
    track = circle()
    x = [0.0, 0.8, math.pi / 2 + 0.2, 8.0, 0.0, 0.27, 0.09, 50.0]  # off-centre, off-heading
    runs = []
    for seed in (5, 5, 6):
        policy = policy_on(track)
        policy.reset(seed=seed)
        runs.append(np.array([policy.act(np.zeros(1), info(x)) for _ in range(3)]))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])
    assert np.all(np.isfinite(runs[0])) and np.all(np.abs(runs[0]) <= 1.0)


def test_reset_forgets_the_previous_solution():
    x = info([0.0, 1.0, 0.2, 8.0, 0, 0, 0, 0])
    policy = policy_on(straight())
    policy.reset(seed=1)
    first = policy.act(np.zeros(1), x)
    policy.reset(seed=1)
    np.testing.assert_array_equal(policy.act(np.zeros(1), x), first)
    policy.reset(seed=1)
    policy.act(np.zeros(1), x)
    warm = policy.act(np.zeros(1), x)  # seeded by the previous solution, not forgotten
    assert not np.array_equal(warm, first)


@pytest.mark.parametrize("state", [
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.45, 0.0],  # at rest, wheels steered
    [0.0, 1.74, 0.4, 8.0, 0.5, 0.8, 0.5, 600.0],  # at the edge, every actuator at its bound
    [0.0, -1.9, -0.6, 18.0, -1.0, -1.0, -0.5, -1200.0],  # beyond the edge at speed
    [2500.0, 0.0, 3.0, 30.0, 3.0, 3.0, 0.0, 0.0],  # wild: sideways, spinning, third lap
])
def test_actions_are_finite_and_in_bounds_whatever_the_state(state):
    policy = policy_on(straight())
    policy.reset(seed=0)
    for _ in range(2):
        action = policy.act(np.zeros(1), info(state))
        assert action.shape == (2,)
        assert np.all(np.isfinite(action)) and np.all(np.abs(action) <= 1.0)
    u = policy.last_plan.inputs
    assert np.all(np.abs(u[:, 0]) <= 1.0) and np.all(np.abs(u[:, 1]) <= 5000.0)


def test_non_finite_state_falls_back_and_is_counted():
    policy = policy_on(straight())
    policy.reset(seed=0)
    policy.act(np.zeros(1), info([0.0, 0.5, 0.1, 8.0, 0, 0, 0, 0]))
    action = policy.act(np.zeros(1), info([np.nan] * 8))
    assert np.all(np.isfinite(action)) and np.all(np.abs(action) <= 1.0)
    assert policy.stats["n_fallbacks"] == 1
    policy.act(np.zeros(1), info([0.0, 0.5, 0.1, 8.0, 0, 0, 0, 0]))
    assert policy.last_plan.stats["n_fallbacks"] == 1


def test_action_the_shell_cannot_form_is_replaced_by_the_guard():
    policy = policy_on(straight(), action_mode="absolute")
    policy.reset(seed=0)
    action = policy.act(np.zeros(1), info([np.nan] * 8))  # no state to target from
    np.testing.assert_array_equal(action, [0.0, 0.0])
    assert policy.guard.stats["n_nonfinite"] == 1
    policy.act(np.zeros(1), info([0.0, 0.5, 0.1, 8.0, 0, 0, 0, 0]))
    assert policy.guard.stats == {"n_actions": 2.0, "n_nonfinite": 1.0, "n_clipped": 0.0}
    policy.reset(seed=0)
    assert policy.guard.stats["n_actions"] == 0


def test_last_plan_is_replaced_and_describes_the_horizon():
    policy = policy_on(straight())
    assert isinstance(policy, SupportsPlan) and policy.last_plan is None
    policy.reset(seed=0)
    x = np.array([0.0, 0.5, 0.0, 7.0, 0.0, 0.0, 0.0, 0.0])
    policy.act(np.zeros(1), info(x))
    first = policy.last_plan
    policy.act(np.zeros(1), info(x))
    assert isinstance(first, Plan) and policy.last_plan is not first
    assert first.t.shape == (21,) and first.t[-1] == pytest.approx(2.4)
    assert first.states.shape == (21, 8) and first.inputs.shape == (20, 2)
    np.testing.assert_array_equal(first.states[0], x)
    assert first.stats["n_rollouts"] == 491 and math.isfinite(first.cost)


def test_action_is_the_plans_first_input_scaled():
    policy = policy_on(straight())
    policy.reset(seed=2)
    action = policy.act(np.zeros(1), info([0.0, 1.0, 0.25, 7.0, 0, 0, 0, 0]))
    u0 = policy.last_plan.inputs[0]
    np.testing.assert_allclose(action, u0 / [1.0, 5000.0], rtol=1e-12)
    assert action[0] < 0.0  # heading for the left edge: steer right


def test_absolute_action_mode_targets_the_state_after_one_period():
    policy = GaMpcPolicy(PolicyContext(track=straight(), action_mode="absolute"))
    policy.reset(seed=2)
    x = np.array([0.0, 1.0, 0.25, 7.0, 0, 0, 0.1, 100.0])
    action = policy.act(np.zeros(1), info(x))
    u0 = policy.last_plan.inputs[0]
    delta = 0.1 + u0[0] * 0.05
    tau = 100.0 + u0[1] * 0.05
    np.testing.assert_allclose(action, [delta / 0.5, 2 * (tau + 1200) / 1800 - 1], rtol=1e-12)


def test_plans_with_the_contexts_nominal_vehicle_not_the_plant():
    import gymnasium as gym

    import ga_drive_env  # noqa: F401

    env = gym.make("GaDrive/UrbanLap-v0", mu=0.3)
    from_env = PolicyContext.from_env(env)
    assert from_env.vehicle.mu == 0.7  # the plant's 0.3 is not handed to the planner
    x = info([0.0, 1.0, 0.25, 8.0, 0, 0, 0, 0])

    def cost(ctx):
        policy = GaMpcPolicy(ctx)
        policy.reset(seed=0)
        policy.act(np.zeros(1), x)
        return policy.last_plan.cost

    nominal = cost(PolicyContext(track=from_env.track))
    assert cost(from_env) == nominal
    assert cost(PolicyContext(track=from_env.track, vehicle=VehicleParams(mu=0.3))) != nominal


def test_shift_ramp_rebases_b_on_the_elapsed_time():
    genes = np.array([0.01, 0.2, -30.0, 500.0])
    np.testing.assert_allclose(shift_ramp(genes, 0.4), [0.01, 0.204, -30.0, 488.0])
    np.testing.assert_array_equal(genes, [0.01, 0.2, -30.0, 500.0])  # not in place


def test_shift_option_changes_the_plan():
    x = info([0.0, 1.0, 0.25, 7.0, 0, 0, 0, 0])
    actions = []
    for shift in (False, True):
        policy = GaMpcPolicy(PolicyContext(track=straight()), GAConfig(shift_previous=shift))
        policy.reset(seed=0)
        actions.append([policy.act(np.zeros(1), x) for _ in range(2)])
    np.testing.assert_array_equal(actions[0][0], actions[1][0])  # nothing to shift at first
    assert not np.array_equal(actions[0][1], actions[1][1])


def test_obstacle_ahead_changes_the_plan():
    x = info([0.0, 0.0, 0.0, 8.0, 0, 0, 0, 0])
    blocked = info(x["state"], np.array([[12.0, 0.0, 0.0, 0.0, 0.0, 2.0, 1.0]]))
    policy = policy_on(straight())
    policy.reset(seed=0)
    for _ in range(5):
        policy.act(np.zeros(1), blocked)
    predicted = policy.last_plan.states
    assert np.abs(predicted[:, 1]).max() > 0.5 or predicted[-1, 3] < 6.0  # swerves or brakes


@pytest.mark.parametrize("planner", ["ga-mpc", "mppi"])
def test_time_plans_runs_and_counts_the_rollouts(planner):
    track = straight()
    track.heading = lambda s: 0.0
    timing = time_plans(planner, n_plans=2, repeats=1, track=track, n_threads=1)
    assert timing.n_threads == 1 and timing.plans_per_s > 0  # a smoke test, not a benchmark
    assert timing.n_rollouts == (491 if planner == "ga-mpc" else 500)
