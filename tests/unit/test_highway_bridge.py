"""highway-env bridge: racetrack-v1's road as our Track, and the state/obstacle/action adapter.

Golden values come from the racetrack's construction (highway_env/envs/racetrack_env.py):
lane 0 of ``a -> b`` runs from (42, 0) to (100, 0), lane 1 five metres to its left, so the
centre line between them is y = 2.5 and our s = 0 sits 3 m into it, at (45, 2.5); ``b -> c``
is an arc about (100, -20), lane 0 of radius 20 and the centre line of radius 22.5, turning
right (clockwise) from phase 90 deg.
"""

from __future__ import annotations

import dataclasses
import json
import math
import warnings
from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest
from conftest import skip_without

skip_without("highway")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from ga_drive_env import ENV_ID  # noqa: E402
from ga_drive_env.highway.bridge import BridgeConfig, ego_state, highway_vehicle  # noqa: E402
from ga_drive_env.highway.env import HighwayBridgeEnv  # noqa: E402
from ga_drive_env.highway.track import (  # noqa: E402
    RACETRACK_ID,
    fit_deviation,
    loop_nodes,
    racetrack_loop,
    racetrack_track,
    road_network,
)
from ga_drive_env.info import TERMINATION_REASONS, TRUNCATION_REASONS  # noqa: E402
from ga_drive_env.kernels.step import STATUS_NAMES  # noqa: E402
from ga_drive_env.kernels.vehicle import integrate  # noqa: E402
from ga_drive_env.observation import observation_size  # noqa: E402
from ga_drive_env.state import (  # noqa: E402
    IX_DELTA,
    IX_OMEGA,
    IX_PSI,
    IX_S,
    IX_TAU,
    IX_VX,
    IX_VY,
    IX_Y,
)
from planners.context import PolicyContext  # noqa: E402
from planners.evaluation.episode import run_episode  # noqa: E402
from planners.registry import make_policy  # noqa: E402

S_AT_B = 55.0
"""Our s at node b: a->b is 58 m long and s = 0 is 3 m into it [m]."""


@pytest.fixture(scope="module")
def track():
    return racetrack_track()


@pytest.fixture()
def bridge(track):
    env = HighwayBridgeEnv(track=track)
    yield env
    env.close()


# --- the Track ---------------------------------------------------------------------------


def _piece_length(lane, lateral: float) -> float:
    """Analytic length of a lane piece along the line ``lateral`` to the left of it [m]."""
    if hasattr(lane, "radius"):
        return (lane.radius - lateral * lane.direction) * abs(lane.end_phase - lane.start_phase)
    return float(lane.length)


@pytest.mark.filterwarnings("ignore:.*racetrack-v0 is out of date:DeprecationWarning")
def test_the_default_racetrack_v1_has_v0s_road_and_warns_no_deprecation(track):
    assert BridgeConfig().env_id == RACETRACK_ID == "racetrack-v1" == track.name
    np.testing.assert_array_equal(racetrack_loop("racetrack-v0").reference,
                                  racetrack_loop().reference)  # so v0's documented Track holds
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        HighwayBridgeEnv(BridgeConfig(duration=0.1), track=track).close()


def test_track_reproduces_racetrack_centre_line(track):
    loop = racetrack_loop()
    network = road_network()
    nodes = loop_nodes(network, "a")
    pieces = [network.graph[a][b][0] for a, b in zip(nodes, (*nodes[1:], nodes[0]), strict=True)]
    length = 0.0
    for lane, nxt in zip(pieces, pieces[1:] + pieces[:1], strict=True):
        h = lane.heading_at(lane.length)
        gap = nxt.position(0.0, 2.5) - lane.position(lane.length, 2.5)
        length += _piece_length(lane, 2.5) + gap @ np.array([math.cos(h), math.sin(h)])
    assert loop.length == pytest.approx(length, rel=1e-5)
    deviation = fit_deviation(track, loop)
    assert deviation["away_m"] < 0.05
    assert abs(track.length / length - 1.0) < 0.005
    assert deviation["joints_m"] < 0.25  # joints mismatch by up to 1.2 m along, 0.22 m across
    assert loop.joint_gaps.max() == pytest.approx(1.204, abs=1e-3)


def test_track_carries_road_width_bounds_and_orientation(track):
    assert track.road_width == 10.0
    assert (track.bound_low, track.bound_high) == (-4.0, 4.0)
    assert track.to_global(0.0, 0.0) == pytest.approx([45.0, 2.5], abs=0.01)
    assert float(track.heading(10.0)) == pytest.approx(0.0, abs=1e-3)
    s, y = track.to_frenet(60.0, 4.0)  # world +y is left of travel along +x
    assert (float(s), float(y)) == pytest.approx((15.0, 1.5), abs=0.01)
    table = track.table()
    assert table.theta[-1] - table.theta[0] == pytest.approx(-2.0 * math.pi)  # clockwise
    assert float(track.curvature(S_AT_B + 15.0)) == pytest.approx(-1.0 / 22.5, rel=0.01)


def test_loop_walk_rejects_a_fork():
    network = SimpleNamespace(graph={"a": {"b": [], "c": []}, "b": {"a": []}})
    with pytest.raises(ValueError, match="exactly one"):
        loop_nodes(network, "a")


def test_planners_read_bounds_from_track(track):
    narrow = dataclasses.replace(track, bound_low=-1.75, bound_high=1.75)
    s = 20.0
    info = {"state": np.array([s, 3.0, float(track.heading(s)), 10.0, 0.0, 0.0, 0.0, 6.0]),
            "obstacles": np.zeros((0, 7)), "v_ref": 10.0}
    for name in ("ga-mpc", "mppi"):
        costs = []
        for t in (track, narrow):
            policy = make_policy(name, PolicyContext(track=t, vehicle=highway_vehicle()))
            policy.reset(seed=0)
            policy.act(np.zeros(0), info)
            costs.append(policy.last_plan.cost)
        assert costs[0] < 1e-3 * costs[1], name  # y = 3 m is inside +-4 m, far outside 1.75


def test_our_env_runs_on_the_racetrack_track(track):
    env = gym.make(ENV_ID, track=track, v_ref=10.0)
    policy = make_policy("pure-pursuit", PolicyContext.from_env(env))
    obs, info = env.reset(seed=0)
    for _ in range(60):
        obs, _, terminated, truncated, info = env.step(policy.act(obs, info))
        assert not (terminated or truncated)
    assert info["progress"] > 25.0
    assert abs(info["state"][IX_Y]) < 1.0
    env.close()


# --- the adapter -------------------------------------------------------------------------


def test_state_and_obstacles_on_a_hand_placed_scene(bridge):
    bridge.reset(seed=0)
    ego = bridge.highway_env.unwrapped.vehicle
    other = next(v for v in bridge.highway_env.unwrapped.road.vehicles if v is not ego)
    ego.position, ego.heading, ego.speed = np.array([60.0, 4.0]), 0.1, 8.0
    phase = math.pi / 4.0  # on b->c, lane 0 (radius 20, the inner lane), 45 deg into the arc
    other.position = np.array([100.0 + 20.0 * math.cos(phase), -20.0 + 20.0 * math.sin(phase)])
    other.heading, other.speed = phase - math.pi / 2.0, 6.0
    other.action = {"steering": 0.2, "acceleration": 0.0}
    obs, info = bridge.observe()
    x = info["state"]
    assert x[IX_S] == pytest.approx(15.0, abs=0.01)
    assert x[IX_Y] == pytest.approx(1.5, abs=0.005)
    assert x[IX_PSI] == 0.1
    assert (x[IX_VX], x[IX_VY], x[IX_OMEGA], x[IX_DELTA]) == (8.0, 0.0, 0.0, 0.0)
    assert x[IX_TAU] == pytest.approx(0.38 * 10.0**2 * 0.3 / 2.0)  # drag at the reset speed
    beta = math.atan(0.5 * math.tan(0.2))
    (row,) = info["obstacles"]
    assert row[0] == pytest.approx(S_AT_B + 22.5 * phase, abs=0.02)
    assert row[1] == pytest.approx(-2.5, abs=0.005)
    assert row[2] == pytest.approx(0.0, abs=2e-3)
    assert row[3] == pytest.approx(6.0 * math.cos(beta) * 22.5 / 20.0, rel=0.01)
    assert row[4] == pytest.approx(6.0 * math.sin(beta), abs=0.01)
    assert row[5:] == pytest.approx([5.0 / math.sqrt(2.0), 2.0 / math.sqrt(2.0)])
    assert obs.shape == (observation_size(10, 3),) and np.isfinite(obs).all()


def test_clearance_of_two_cars_in_line(bridge):
    bridge.reset(seed=0)
    ego = bridge.highway_env.unwrapped.vehicle
    other = next(v for v in bridge.highway_env.unwrapped.road.vehicles if v is not ego)
    ego.position, ego.heading = np.array([60.0, 2.5]), 0.0
    other.position, other.heading = np.array([70.0, 2.5]), 0.0
    _, info = bridge.observe()
    assert info["clearances"] == pytest.approx([10.0 - 2.0 * 5.0 / math.sqrt(2.0)], abs=1e-6)


def test_ego_state_slip_and_unwrapping(track):
    x = ego_state(track, np.array([60.0, 4.0]), 0.25, 0.15, 8.0, 0.2, 0.05, 100.0,
                  s_previous=track.length + 14.9)
    assert x[IX_S] == pytest.approx(track.length + 15.0, abs=0.01)
    assert x[IX_PSI] == pytest.approx(0.1)
    assert (x[IX_VX], x[IX_VY]) == pytest.approx((8.0 * math.cos(0.15), 8.0 * math.sin(0.15)))
    assert (x[IX_OMEGA], x[IX_DELTA], x[IX_TAU]) == (0.2, 0.05, 100.0)


def _kinematic_steering(kappa: float) -> float:
    """highway-env steering with path curvature ``kappa``, by bisection on its model."""
    lo, hi = -math.pi / 4.0, math.pi / 4.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if math.sin(math.atan(0.5 * math.tan(mid))) / 2.5 < kappa:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def test_curvature_mapping(track):
    bridge = HighwayBridgeEnv(BridgeConfig(mapping="curvature"), track=track)
    bridge.reset(seed=0)
    ego = bridge.highway_env.unwrapped.vehicle
    v0 = float(ego.speed)
    tau0 = 0.38 * v0**2 * 0.3 / 2.0
    _, _, terminated, _, info = bridge.step(np.array([0.5, 0.4]))  # 0.5 rad/s, 2000 N m/s
    assert not terminated
    delta_mean, tau_mean = 0.5 * 0.025, tau0 + 50.0
    accel = (2.0 * tau_mean / 0.3 - 0.38 * v0**2) / 1200.0
    beta = math.atan(1.4 * math.tan(delta_mean) / 2.5)
    kappa = math.tan(delta_mean) * math.cos(beta) / 2.5  # our car's kinematic curvature
    steering = _kinematic_steering(kappa)
    expected = [accel / 5.0, steering / (math.pi / 4.0)]  # highway-env's float32 action
    assert bridge.highway_action == pytest.approx(expected, rel=1e-6)
    assert ego.action["steering"] == pytest.approx(steering, rel=1e-6)
    assert ego.action["acceleration"] == pytest.approx(accel, rel=1e-6)
    x = info["state"]
    assert (x[IX_DELTA], x[IX_TAU]) == pytest.approx((0.025, tau0 + 100.0))
    assert x[IX_OMEGA] == pytest.approx(v0 * kappa, rel=1e-6)  # same yaw rate as our car
    assert x[IX_VY] == pytest.approx(ego.speed * math.sin(math.atan(0.5 * math.tan(steering))))
    assert info["input"] == pytest.approx([0.5, 2000.0])
    bridge.close()


def test_emulate_mapping_meets_our_model_prediction(bridge):
    _, info = bridge.reset(seed=0)
    x0 = info["state"].copy()
    _, _, _, _, info = bridge.step(np.array([0.8, -0.5]))  # 0.8 rad/s, -2500 N m/s
    predicted = np.empty(8)
    integrate(x0, np.array([0.8, -2500.0]), 0.01, 5, bridge.track.table(),
              bridge.nominal_vehicle.kernel(), predicted, np.empty((5, 8)))
    ego = bridge.highway_env.unwrapped.vehicle
    course = ego.heading + math.atan(0.5 * math.tan(ego.action["steering"]))
    # highway-env's action is float32: 1e-7 of the steering range
    assert course == pytest.approx(predicted[IX_PSI] + math.atan2(predicted[IX_VY],
                                                                  predicted[IX_VX]), abs=1e-6)
    assert ego.speed == pytest.approx(math.hypot(predicted[IX_VX], predicted[IX_VY]), abs=1e-4)
    x = info["state"]
    assert x[IX_PSI] + math.atan2(x[IX_VY], x[IX_VX]) == pytest.approx(course, abs=1e-9)
    assert (x[IX_VY], x[IX_OMEGA]) == pytest.approx((predicted[IX_VY], predicted[IX_OMEGA]),
                                                    rel=1e-4)
    assert (x[IX_DELTA], x[IX_TAU]) == pytest.approx((predicted[IX_DELTA], predicted[IX_TAU]))


def test_direct_mapping_and_config_checks(track):
    bridge = HighwayBridgeEnv(BridgeConfig(mapping="direct"), track=track)
    bridge.reset(seed=0)
    bridge.step(np.array([1.0, 0.0]))
    assert bridge.highway_env.unwrapped.vehicle.action["steering"] == pytest.approx(0.025,
                                                                                    abs=1e-6)
    bridge.close()
    with pytest.raises(ValueError, match="multiple"):
        BridgeConfig(simulation_frequency=15)
    with pytest.raises(ValueError, match="mapping"):
        BridgeConfig(mapping="magic")
    with pytest.raises(ValueError, match=r"BridgeConfig.policy_frequency must be an integer >= 1"):
        BridgeConfig(policy_frequency=2.5)
    with pytest.raises(ValueError, match=r"BridgeConfig.v_ref must be finite and > 0"):
        BridgeConfig(v_ref=float("nan"))


def test_pure_pursuit_drives_the_racetrack(bridge, track):
    policy = make_policy("pure-pursuit", PolicyContext.from_env(bridge))
    obs, info = bridge.reset(seed=3)
    policy.reset(seed=3)
    for _ in range(40):
        obs, _, terminated, truncated, info = bridge.step(policy.act(obs, info))
        assert not (terminated or truncated)
        assert np.isfinite(info["state"]).all() and np.isfinite(obs).all()
    assert info["progress"] == pytest.approx(info["time"] * info["state"][IX_VX], rel=0.2)
    assert info["time"] == pytest.approx(2.0)


# --- the gymnasium.Env and the one episode loop -------------------------------------------


def test_bridge_env_passes_gymnasium_env_checker(bridge):
    check_env(bridge, skip_render_check=True)
    assert bridge.action_space.shape == (2,) and bridge.action_space.dtype == np.float32
    obs, info = bridge.reset(seed=1)
    assert bridge.observation_space.contains(obs)
    assert info["termination"] is None


def test_policy_context_from_bridge_env(bridge, track):
    context = PolicyContext.from_env(bridge)
    assert context.track is track
    assert context.vehicle == highway_vehicle()
    assert context.dt == 0.05
    assert context.action_mode == "rate"


def test_run_episode_drives_the_bridge_env(track):
    env = HighwayBridgeEnv(BridgeConfig(duration=1.0), track=track)
    policy = make_policy("pure-pursuit", PolicyContext.from_env(env))
    result = run_episode(env, policy, seed=2)
    # the same episode by hand: the loop records what the env returns, step by step
    obs, info = env.reset(seed=2)
    policy.reset(seed=2)
    states, stage_costs = [info["state"]], []
    while True:
        obs, _, terminated, truncated, info = env.step(policy.act(obs, info))
        states.append(info["state"])
        stage_costs.append(info["stage_cost"])
        if terminated or truncated:
            break
    env.close()
    assert result.termination == "time_limit" == info["termination"]
    assert np.array_equal(result.states, np.array(states))
    assert np.array_equal(result.stage_costs, np.array(stage_costs))
    assert result.states.shape == (21, 8)  # 1 s at 20 Hz, plus the reset state
    assert result.t[-1] == pytest.approx(1.0)
    assert result.obstacles.shape == (21, 1, 7) and result.clearances.shape == (21, 1)
    assert result.obstacle_names == ("IDMVehicle 0",)
    spec = result.spec
    assert (spec.scenario, spec.track, spec.v_ref, spec.time_limit) == (
        "racetrack-v1", "highway:racetrack-v1", 10.0, 1.0)
    assert math.isnan(spec.mu)
    assert result.metrics["steps"] == 20


def _place_off_road(ego, other):
    ego.position = np.array([60.0, 8.5])  # s = 15 m, y = 6 m: beyond the 5 m half width


def _place_on_the_other_car(ego, other):
    other.position = ego.position.copy()


def _turn_around(ego, other):
    ego.heading = ego.heading + math.pi


@pytest.mark.parametrize(("place", "reason"), [(_place_off_road, "off_road"),
                                               (_place_on_the_other_car, "collision"),
                                               (_turn_around, "loss_of_control")])
def test_terminations_are_urban_laps(bridge, place, reason):
    assert STATUS_NAMES[1:] == TERMINATION_REASONS  # UrbanLapEnv's reasons, in its order
    bridge.reset(seed=0)
    ego = bridge.highway_env.unwrapped.vehicle
    place(ego, next(v for v in bridge.highway_env.unwrapped.road.vehicles if v is not ego))
    bridge.observe()
    _, _, terminated, truncated, info = bridge.step(np.zeros(2))
    assert info["termination"] == reason
    assert (terminated, truncated) == (True, False)


def test_time_limit_truncates(track):
    env = HighwayBridgeEnv(BridgeConfig(duration=0.5), track=track)
    env.reset(seed=0)
    ends = []
    for _ in range(20):
        _, _, terminated, truncated, info = env.step(np.zeros(2))
        ends.append((terminated, truncated, info["termination"]))
        if terminated or truncated:
            break
    env.close()
    # highway-env's clock adds 0.05 s per step: 10 of them make 0.49999999999999994 s
    assert ends == [(False, False, None)] * 10 + [(False, True, "time_limit")]
    assert info["time"] >= 0.5
    assert "time_limit" in TRUNCATION_REASONS


def test_evaluate_script_on_highway(tmp_path):
    from planners.cli.evaluate import main

    assert main(["--env", "highway:racetrack-v1", "--policy", "pure-pursuit", "--seeds", "0",
                 "--time-limit", "1", "--out", str(tmp_path), "--run-name", "hw", "--quiet",
                 "--no-figures"]) == 0
    summary = (tmp_path / "hw" / "summary.md").read_text()
    assert "| policy | episodes | survived | collisions | off road |" in summary
    assert "| pure-pursuit | 1 | 1 | 0 | 0 |" in summary
    (row,) = json.loads((tmp_path / "hw" / "metrics.json").read_text())
    # the whole second driven: survived; no lap ends a highway episode: not completed
    assert (row["termination"], row["survived"], row["completed"]) == ("time_limit", True, False)
    with pytest.raises(SystemExit):
        main(["--env", "highway:racetrack-v1", "--scenario", "lap"])
