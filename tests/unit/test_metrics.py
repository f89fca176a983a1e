import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from ga_drive_env.kernels.chs import TrackTable
from ga_drive_env.state import IX_OMEGA, IX_S, IX_TAU, IX_VX, IX_VY, IX_Y, NX
from ga_drive_env.tracks.track import load_track
from ga_drive_env.vehicle import VehicleParams
from planners.evaluation.episode import EpisodeSpec
from planners.evaluation.metrics import (
    METRIC_COLUMNS,
    METRICS,
    Metric,
    body_accelerations,
    episode_metrics,
    plan_time_stats,
    rms,
    rms_jerk,
    time_beyond,
)

STRAIGHT = TrackTable(1000.0, 1.0, np.zeros(1001), np.zeros(1001))
P = VehicleParams()


def test_rms_and_time_beyond_on_hand_values():
    assert rms(np.array([3.0, 4.0])) == pytest.approx(math.sqrt(12.5))
    y = np.array([0.0, 1.8, 2.0, 1.0, -1.9, -1.75])
    assert time_beyond(y, -1.75, 1.75, 0.05) == pytest.approx(0.15)


def test_jerk_of_a_linear_acceleration_ramp():
    t = np.arange(0, 2, 0.05)
    acc = np.column_stack([2.0 * t, -1.5 * t])  # jerk (2, -1.5): norm 2.5
    assert rms_jerk(acc, 0.05) == pytest.approx(2.5)


def test_plan_time_stats_leave_the_first_plan_apart():
    stats = plan_time_stats(np.array([2.5, 0.01, 0.02, 0.03]), 0.05)  # a 2.5 s compile first
    assert stats["first_plan_ms"] == pytest.approx(2500.0)
    assert stats["plan_time_mean_ms"] == pytest.approx(20.0)
    assert stats["plan_time_max_ms"] == pytest.approx(30.0)
    assert stats["real_time_factor"] == pytest.approx(0.4)
    assert 28.0 < stats["plan_time_p95_ms"] <= 30.0


@pytest.mark.parametrize("plan_times, first", [([], math.nan), ([0.004], 4.0)])
def test_plan_time_stats_without_steady_plans_are_nan(plan_times, first):
    stats = plan_time_stats(np.array(plan_times), 0.05)
    assert stats.pop("first_plan_ms") == pytest.approx(first, nan_ok=True)
    assert all(math.isnan(v) for v in stats.values()) and len(stats) == 4


def test_body_accelerations_of_a_steady_turn_and_a_straight_drive():
    x = np.zeros((2, NX))
    x[0, IX_VX] = 10.0
    x[0, IX_TAU] = 300.0
    acc = body_accelerations(x, np.zeros((1, 2)), STRAIGHT, P.kernel())
    assert acc[0, 0] == pytest.approx((2 * 300 / 0.3 - 0.38 * 100) / 1200)
    assert acc[0, 1] == pytest.approx(0.0)
    # V_x = 10 m/s, V_y = 0, omega = 0.5 rad/s: the rear slip angle is -1.4 * 0.5 / 10 and
    # a_y = dV_y/dt + omega V_x = 2 (F_rc + F_fc cos delta) / M with F from eq:GA_model3
    x[0, IX_OMEGA] = 0.5
    x[0, IX_TAU] = 0.0
    acc = body_accelerations(x, np.zeros((1, 2)), STRAIGHT, P.kernel())
    eps = P.eps0 * math.exp(-10.0)
    d = P.peak_force

    def pac(a):
        return -d * math.sin(P.c * math.atan(P.b * a + P.e * (math.atan(P.b * a) - P.b * a)))

    f_f = pac(1.1 * 0.5 / (10 + eps))
    f_r = pac(-1.4 * 0.5 / (10 + eps))
    assert acc[0, 1] == pytest.approx(2 * (f_r + f_f) / P.m, rel=1e-9)


def _sliding_states(n: int, v_y: float = 1.0) -> np.ndarray:
    """States of a car sliding sideways at ``v_y`` [m/s] (both axles' slip alike)."""
    x = np.zeros((n + 1, NX))
    x[:, IX_S] = np.linspace(0.0, 900.0, n + 1)
    x[:, IX_VX] = 8.0
    x[:, IX_VY] = v_y
    return x


def test_lateral_acceleration_of_the_plant_stays_under_its_friction_ceiling():
    # the Pacejka peak is mu F_z per tyre, four tyres carry m g: |a_y| <= mu g
    x = _sliding_states(40)
    x[:, IX_VY] = np.linspace(0.0, 4.0, 41)  # slip angles from 0 past the tyres' peak
    plant = dataclasses.replace(P, mu=0.2).kernel()
    a_y = np.abs(body_accelerations(x, np.zeros((40, 2)), STRAIGHT, plant)[:, 1])
    g = P.fz * 4 / P.m
    assert a_y.max() <= 0.2 * g * (1 + 1e-12)
    assert a_y.max() > 0.98 * 0.2 * g  # the peak is reached, so the bound is what is tested
    nominal = np.abs(body_accelerations(x, np.zeros((40, 2)), STRAIGHT, P.kernel())[:, 1])
    # the peak force scales with mu
    np.testing.assert_allclose(nominal[1:] / a_y[1:], 0.7 / 0.2, rtol=1e-9)


def test_body_accelerations_follow_the_friction_patches():
    from ga_drive_env.friction import FrictionPatch, FrictionProfile

    profile = FrictionProfile(base=0.7, patches=(FrictionPatch(200.0, 400.0, 0.3),))
    x = _sliding_states(9)  # s = 0, 100, ..., 800: 300 m on the patch, 200 and 400 on ramps
    acc = body_accelerations(x, np.zeros((9, 2)), STRAIGHT, P.kernel(), profile.breakpoints())
    for k in range(9):
        own = dataclasses.replace(P, mu=float(profile.at(x[k, IX_S]))).kernel()
        alone = body_accelerations(x[k:k + 2], np.zeros((1, 2)), STRAIGHT, own)
        np.testing.assert_allclose(acc[k], alone[0], rtol=1e-12)
    assert abs(acc[3, 1]) == pytest.approx(abs(acc[0, 1]) * 0.3 / 0.7, rel=1e-9)


@pytest.mark.slow
def test_comfort_metrics_of_an_episode_use_the_plant_friction():
    from planners.evaluation.episode import run_spec

    spec = EpisodeSpec("pure-pursuit", "friction", 8.0, 0.2, 0, time_limit=30.0)
    result = run_spec(spec, record_plans=False)
    track = load_track("urban_lap").table()
    plant = body_accelerations(result.states, result.inputs, track,
                               dataclasses.replace(P, mu=0.2).kernel())
    nominal = body_accelerations(result.states, result.inputs, track, P.kernel())
    assert result.metrics["rms_lat_accel_mps2"] == rms(plant[:, 1])
    assert result.metrics["rms_jerk_mps3"] == rms_jerk(plant, 0.05)
    assert rms(nominal[:, 1]) > 2.0 * rms(plant[:, 1])  # the planner's car would be far off


def test_episode_metrics_of_a_hand_made_trajectory():
    n = 101  # 100 steps of 0.05 s at 8 m/s with a lateral wobble
    states = np.zeros((n, NX))
    states[:, IX_VX] = 8.0
    states[:, IX_S] = np.arange(n) * 0.4
    states[:, IX_Y] = 2.0 * np.sin(np.linspace(0, np.pi, n))  # peaks at 2 m
    clearances = np.column_stack([np.linspace(5, 0.5, n), np.full(n, 3.0)])
    m = episode_metrics(states=states, inputs=np.tile([0.2, -100.0], (n - 1, 1)),
                        clearances=clearances, plan_times=np.full(n - 1, 0.002),
                        stage_costs=np.full(n - 1, 0.1), termination="lap_complete", v_ref=10.0,
                        dt=0.05, y_bounds=(-1.75, 1.75), track=STRAIGHT,
                        vehicle_kernel=P.kernel())
    assert m["completed"] and not m["collided"]
    assert m["lap_time_s"] == pytest.approx(5.0)
    assert m["mean_speed_mps"] == pytest.approx(8.0)
    assert m["rms_speed_error_mps"] == pytest.approx(2.0)
    assert m["max_abs_y_m"] == pytest.approx(2.0, abs=1e-3)
    beyond = np.count_nonzero(np.abs(states[1:, IX_Y]) > 1.75) * 0.05
    assert m["time_beyond_bound_s"] == pytest.approx(beyond) and beyond > 0
    assert m["min_clearance_m"] == pytest.approx(0.5)
    assert m["max_steer_rate_radps"] == pytest.approx(0.2)
    assert m["closed_loop_cost"] == pytest.approx(10.0)
    assert m["progress_m"] == pytest.approx(40.0)
    assert m["real_time_factor"] == pytest.approx(0.04)
    computed = [c.name for c in METRICS if c.compute is not None]
    assert list(m) == computed  # every computed column, in table order


def test_time_beyond_the_bound_follows_bounds_that_vary_along_the_road():
    n = 5
    states = np.zeros((n, NX))
    states[:, IX_VX] = 8.0
    states[:, IX_Y] = [0.0, 1.5, 0.0, -2.5, -2.5]
    low = np.array([-1.75, -1.75, -1.75, -2.0, -3.0])  # the road widens on the right
    high = np.array([1.75, 1.25, 1.75, 1.75, 1.75])  # and narrows on the left at state 1

    def beyond(y_bounds):
        return episode_metrics(
            states=states, inputs=np.zeros((n - 1, 2)), clearances=np.ones((n, 1)),
            plan_times=np.zeros(n - 1), stage_costs=np.zeros(n - 1), termination="lap_complete",
            v_ref=8.0, dt=0.05, y_bounds=y_bounds, track=STRAIGHT,
            vehicle_kernel=P.kernel())["time_beyond_bound_s"]

    # the local bounds: beyond at state 1 (1.5 > 1.25) and 3 (-2.5 < -2.0), not at 4 (-3.0)
    assert beyond((low, high)) == pytest.approx(0.10)
    high[1] = 1.75
    assert beyond((low, high)) == pytest.approx(0.05)  # state 3 only
    assert beyond((-1.75, 1.75)) == pytest.approx(0.10)  # the nominal bounds: states 3 and 4


def test_collision_is_not_completion():
    states = np.zeros((3, NX))
    states[:, IX_VX] = 5.0
    m = episode_metrics(states=states, inputs=np.zeros((2, 2)), clearances=np.full((3, 1), -0.1),
                        plan_times=np.zeros(2), stage_costs=np.zeros(2), termination="collision",
                        v_ref=5.0, dt=0.05, y_bounds=(-1.75, 1.75), track=STRAIGHT,
                        vehicle_kernel=P.kernel())
    assert m["collided"] and not m["completed"] and math.isnan(m["lap_time_s"])


def short_episode(**kwargs):
    states = np.zeros((3, NX))
    states[:, IX_VX] = [5.0, 6.0, 7.0]
    return episode_metrics(states=states, inputs=np.zeros((2, 2)), clearances=np.ones((3, 1)),
                           plan_times=np.zeros(2), stage_costs=np.zeros(2),
                           termination="time_limit", v_ref=5.0, dt=0.05,
                           y_bounds=(-1.75, 1.75), track=STRAIGHT, vehicle_kernel=P.kernel(),
                           **kwargs)


def test_every_column_has_a_unique_name_a_unit_a_meaning_and_a_working_format():
    assert METRIC_COLUMNS == tuple(c.name for c in METRICS)
    assert len(set(METRIC_COLUMNS)) == len(METRICS)
    for c in METRICS:
        assert c.unit and c.description, c.name
        sample = {"-": 1, "s": 1.25}.get(c.unit, 1.25)
        assert c.fmt.format(sample), c.name


def test_configuration_columns_are_the_episode_spec_fields_run_episode_adds():
    spec_fields = {f.name for f in dataclasses.fields(EpisodeSpec)}
    config = [c.name for c in METRICS if c.compute is None]
    assert config == ["policy", "scenario", "track", "v_ref", "mu", "seed"]
    assert set(config) <= spec_fields


def test_a_metric_added_to_the_table_is_computed():
    final = Metric("final_speed_mps", "m/s", "V_x at the end", "{:.2f}", "v end",
                   lambda e: float(e.states[-1, IX_VX]))
    m = short_episode(table=(*METRICS, final))
    assert m["final_speed_mps"] == pytest.approx(7.0)
    assert "final_speed_mps" not in short_episode()


def test_every_column_is_documented_in_the_readme():
    readme = (Path(__file__).parents[2] / "README.md").read_text()
    assert [c for c in METRIC_COLUMNS if f"`{c}`" not in readme] == []
