"""The gradient NMPC reference: its model, its cost stand-ins, its optimum, its policy."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import skip_without

skip_without("nmpc")

import casadi as ca  # noqa: E402

from ga_drive_env.cost import CostWeights  # noqa: E402
from ga_drive_env.kernels.cost import (  # noqa: E402
    input_constraint_cost,
    input_cost,
    state_constraint_cost,
    state_cost,
)
from ga_drive_env.kernels.ellipse import ellipse_gap_approx  # noqa: E402
from ga_drive_env.kernels.vehicle import rk4_step  # noqa: E402
from ga_drive_env.state import IX_PSI, IX_S, IX_TAU, IX_VX, IX_Y, NU, NX  # noqa: E402
from ga_drive_env.vehicle import VehicleParams  # noqa: E402
from planners.context import PolicyContext  # noqa: E402
from planners.ga_mpc import GAConfig, GaMpcPolicy  # noqa: E402
from planners.kernels.planner_model import n_substeps, rollout, tyre_table  # noqa: E402
from planners.nmpc import NMPCConfig  # noqa: E402
from planners.nmpc.cost import GAP_SOFTMIN, gap_standin, stage_terms  # noqa: E402
from planners.nmpc.model import interval_function, model_step_states, road_function  # noqa: E402
from planners.nmpc.policy import NmpcPolicy  # noqa: E402
from planners.registry import make_policy  # noqa: E402

MODEL_DT = 0.06
N_SUB = 2
NO_OBSTACLES = np.zeros((0, 7))


def exact_twin(x0, inputs, track, p):
    """The planner model with exact formulas: the plant's rk4_step on the planner's sub-steps.

    Returns the states at the horizon steps and the sub-step count of every model step.
    """
    x = np.array(x0, dtype=float)
    work = np.empty((5, NX))
    states, counts = [x.copy()], []
    for u in inputs:
        for _ in range(N_SUB):
            n = int(n_substeps(x[IX_VX], MODEL_DT, p))
            counts.append(n)
            for _ in range(n):
                rk4_step(x, u, MODEL_DT / n, track, p, x, work)
        states.append(x.copy())
    return np.array(states), np.array(counts)


def start_state(track, s, v, y=0.0, heading_error=0.0):
    """Along the road at ``s`` (any track with a table), torque balancing the drag."""
    table = track.table()
    x = np.zeros(NX)
    x[IX_S], x[IX_Y], x[IX_VX] = s, y, v
    x[IX_PSI] = float(np.interp(s, np.arange(table.theta.size) * table.ds, table.theta))
    x[IX_PSI] += heading_error
    x[IX_TAU] = VehicleParams().drag_torque(v)
    return x


@pytest.fixture(scope="module")
def straight_context(make_straight_table, make_table_track):
    return PolicyContext(track=make_table_track(make_straight_table()))


@pytest.mark.parametrize("v", [8.0, 4.0, 1.0, 0.2])
def test_model_reproduces_planner_rollout(urban_lap, v):
    """Through turn 2, from 8 m/s down to walking pace (up to 7 sub-steps per model step)."""
    table = urban_lap.table()
    p = VehicleParams().kernel()
    rng = np.random.default_rng(int(10 * v))
    inputs = np.column_stack((rng.uniform(-0.3, 0.3, 20), rng.uniform(-800.0, 800.0, 20)))
    x0 = start_state(urban_lap, 205.0, v, y=0.3, heading_error=0.05)
    twin, counts = exact_twin(x0, inputs, table, p)
    max_sub = int(counts.max())
    interval = interval_function(road_function(table), p, N_SUB, max_sub)
    ours = model_step_states(x0, inputs, interval, counts, MODEL_DT, N_SUB, max_sub)
    # the same equations, exact tyres: agreement to rounding
    assert np.max(np.abs(ours - twin)) < 1e-9
    # the planners' own rollout, tabulated tyres and polynomial sines: the table's deviation
    planner = np.empty((21, NX))
    rollout(x0, inputs, MODEL_DT, N_SUB, table, p, tyre_table(p.b, p.c, p.e), planner)
    assert np.max(np.abs(ours - planner)) < 1e-6


def test_stage_cost_matches_kernel_without_obstacles(urban_lap):
    vehicle = VehicleParams()
    c = CostWeights().kernel(vehicle, (urban_lap.bound_low, urban_lap.bound_high), 0.12)
    x, u = ca.SX.sym("x", NX), ca.SX.sym("u", NU)
    v_ref = 8.0
    stage = ca.Function("l", [x, u], [stage_terms(x, u, v_ref, 0.0, [], c, terminal=False)])
    rng = np.random.default_rng(3)
    for _ in range(50):
        xs = np.array([10.0, rng.uniform(-2.0, 2.0), 0.1, rng.uniform(0.0, 18.0),
                       rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-0.5, 0.5),
                       rng.uniform(-1200, 600)])
        us = np.array([rng.uniform(-1.0, 1.0), rng.uniform(-5000.0, 5000.0)])
        kernel = (0.5 * state_cost(xs, v_ref, c) + 0.5 * input_cost(us, c)
                  + state_constraint_cost(xs, c) + input_constraint_cost(us, c)) * c.dt
        assert float(stage(xs, us)) == pytest.approx(kernel, rel=1e-12)


def test_gap_standin_follows_five_line_gap():
    """Within the soft minimum's bias (tau ln 5) of the kernel's gap on driving poses."""
    v = ca.SX.sym("v", 5)
    gap = ca.Function("g", [v], [gap_standin(v[0], v[1], 2.0, 0.95, v[2], v[3], v[4], 2.0,
                                             1.0)])
    rng = np.random.default_rng(7)
    errors = []
    for _ in range(3000):
        y, th1 = rng.uniform(-1.75, 1.75), rng.uniform(-0.5, 0.5)
        dx, yo, th2 = rng.uniform(-15.0, 15.0), rng.uniform(-2.0, 2.0), rng.uniform(-0.5, 0.5)
        kernel = ellipse_gap_approx(0.0, y, th1, 2.0, 0.95, dx, yo, th2, 2.0, 1.0)
        if kernel < 3.0:
            errors.append(float(gap([y, th1, dx, yo, th2])) - kernel)
    errors = np.array(errors)
    assert errors.size > 500
    assert np.all(errors <= 1e-6)
    assert np.all(errors >= -GAP_SOFTMIN * math.log(5.0) - 1e-6)


def test_ipopt_matches_large_ga_on_a_straight(straight_context):
    """Steady on a straight: both at the optimum, within 0.1 %."""
    x0 = start_state(straight_context.track, 100.0, 8.0)
    nmpc = NmpcPolicy(straight_context)
    sol = nmpc.solver.solve(x0, NO_OBSTACLES, 8.0, np.zeros((20, NU)))
    ga = GaMpcPolicy(straight_context, GAConfig(n_pop=200, n_gen=40))
    ga.reset(seed=0)
    plan = ga.plan(x0, NO_OBSTACLES, 8.0)
    ga_cost, _ = nmpc.problem.score(x0, plan.inputs, 8.0, nmpc.problem.predictions(NO_OBSTACLES))
    assert sol.success
    assert sol.cost <= ga_cost * (1.0 + 1e-9)
    assert ga_cost <= sol.cost * 1.001


def test_ramp_optimum_bounds_large_ga_on_a_straight(straight_context):
    """Off-centre on a straight: free optimum <= ramp optimum <= GA, GA within 5 % of ramps."""
    x0 = start_state(straight_context.track, 100.0, 8.0, y=0.8)
    nmpc = NmpcPolicy(straight_context)
    free = nmpc.solver.solve(x0, NO_OBSTACLES, 8.0, np.zeros((20, NU)))
    ramp = nmpc.solver.solve(x0, NO_OBSTACLES, 8.0, np.zeros((20, NU)), ramp=True)
    ga = GaMpcPolicy(straight_context, GAConfig(n_pop=200, n_gen=40))
    ga.reset(seed=0)
    plan = ga.plan(x0, NO_OBSTACLES, 8.0)
    ga_cost, _ = nmpc.problem.score(x0, plan.inputs, 8.0, nmpc.problem.predictions(NO_OBSTACLES))
    assert free.success and ramp.success
    assert free.cost <= ramp.cost * (1.0 + 1e-9)
    assert ramp.cost <= ga_cost * (1.0 + 1e-9)
    assert ga_cost <= ramp.cost * 1.05


def test_policy_acts_in_bounds_and_warm_starts(straight_context, make_step_info):
    policy = make_policy("nmpc:max_iter=50", straight_context)
    assert isinstance(policy, NmpcPolicy)
    policy.reset(seed=0)
    x = start_state(straight_context.track, 100.0, 6.0, y=0.4)
    obstacle = np.array([[125.0, 0.0, 0.0, 0.0, 0.0, 2.0, 1.0]])
    for _ in range(2):
        action = policy.act(np.zeros(1), make_step_info(x, obstacle, v_ref=8.0))
        assert action.shape == (2,) and np.all(np.isfinite(action))
        assert np.all(np.abs(action) <= 1.0)
        plan = policy.last_plan
        assert plan.cost <= plan.stats["warm_start_cost"]
    assert policy.guard.stats["n_actions"] == 2.0
    # the plan's cost is the kernel's score of its inputs
    cost, _ = policy.problem.score(x, plan.inputs, 8.0, policy.problem.predictions(obstacle))
    assert plan.cost == pytest.approx(cost, rel=1e-12)


@pytest.mark.parametrize("field, value", [("max_iter", 0), ("tol", 0.0), ("print_level", 13)])
def test_config_rejects_bad_values(field, value):
    with pytest.raises(ValueError, match=f"NMPCConfig.{field}"):
        NMPCConfig(**{field: value})


def test_study_scores_every_planner_against_ipopt(straight_context):
    from scripts.optimality_gap import (
        GapStudyConfig,
        SampledState,
        _Planners,
        exceptions,
        study_state,
        summary_table,
    )

    config = GapStudyConfig(budgets=((10, 2), (12, 3)), ipopt_max_iter=200)
    x0 = start_state(straight_context.track, 100.0, 7.0, y=0.5)
    state = SampledState("test", 0, x0, NO_OBSTACLES, 8.0, np.zeros((20, NU)), 0.05)
    rows = study_state(_Planners(straight_context, config), state, 0, config)
    by_name = {(r["planner"], r["budget"]): r for r in rows}
    assert by_name[("ipopt", "-")]["ratio"] == 1.0
    assert not exceptions(rows, (12, 3))
    for budget in ("10x2", "12x3"):
        for planner in ("ga-mpc", "mppi"):
            assert by_name[(planner, budget)]["ratio"] >= 1.0 - 1e-9
    # the ramp optimum lies between the free optimum and every GA-MPC plan
    ramp = by_name[("ipopt-ramp", "-")]["ratio"]
    assert 1.0 - 1e-9 <= ramp <= min(by_name[("ga-mpc", b)]["ratio"] for b in ("10x2", "12x3"))
    assert {t["planner"] for t in summary_table(rows, config.budgets)} >= {"ga-mpc", "ipopt"}


def test_study_mppi_plans_at_the_configured_temperature(straight_context):
    from planners.mppi import MPPIConfig
    from scripts.optimality_gap import GapStudyConfig, SampledState, _Planners

    assert GapStudyConfig().mppi_temperature == MPPIConfig().temperature
    x0 = start_state(straight_context.track, 100.0, 7.0, y=0.5)
    state = SampledState("test", 0, x0, NO_OBSTACLES, 8.0, np.zeros((20, NU)), 0.05)
    default, same, hot = (_Planners(straight_context, GapStudyConfig(mppi_temperature=t))
                          .mppi(state, 50, 0)[0] for t in (0.02, 0.02, 5.0))
    np.testing.assert_array_equal(default, same)
    assert not np.allclose(default, hot)
    with pytest.raises(ValueError, match="GapStudyConfig.mppi_temperature"):
        GapStudyConfig(mppi_temperature=-1.0)


def test_gap_script_refuses_an_existing_folder(tmp_path):
    from scripts.optimality_gap import main

    with pytest.raises(SystemExit):
        main(["--out", str(tmp_path)])
