"""A road whose width varies from 4 to 8 m, from a racetrack-database CSV (issue #14).

The env's off-road test, the planners' bounds and GA-MPC in closed loop follow the widths.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from ga_drive_env import ENV_ID
from ga_drive_env.cost import CostWeights
from ga_drive_env.kernels.cost import lateral_bounds
from ga_drive_env.kernels.step import OFF_ROAD, RUNNING, status_of
from ga_drive_env.state import IX_S, IX_VX, IX_Y, NX
from ga_drive_env.tracks.track import Track
from ga_drive_env.vehicle import default_vehicle
from planners.context import PolicyContext
from planners.evaluation.episode import EpisodeSpec, run_episode
from planners.ga_mpc import GaMpcPolicy

N_POINTS = 300


@pytest.fixture(scope="module")
def track(tmp_path_factory) -> Track:
    """A 280 m closed road (radii from 10 m, left and right turns), widths 2-4 m a side."""
    phi = np.linspace(0.0, 2 * np.pi, N_POINTS, endpoint=False)
    r = 40.0 * (1 + 0.22 * np.cos(3 * phi) + 0.08 * np.sin(2 * phi + 0.5)
                + 0.03 * np.cos(7 * phi + 1))
    left = 3.0 + np.sin(2 * phi)
    right = 3.0 - np.sin(3 * phi + 1.0)
    path = tmp_path_factory.mktemp("tracks") / "varying.csv"
    with open(path, "w", encoding="utf-8") as f:
        f.write("# x_m,y_m,w_tr_right_m,w_tr_left_m\n")
        np.savetxt(f, np.column_stack((r * np.cos(phi), r * np.sin(phi), right, left)),
                   fmt="%.4f", delimiter=",")
    return Track.from_csv(path)


def test_the_road_is_4_to_8_m_wide(track):
    s = np.linspace(0.0, track.length, 3000)
    left, right = track.half_widths(s)
    total = left + right
    assert total.min() == pytest.approx(4.0, abs=0.3) and total.max() == pytest.approx(8.0, abs=0.3)
    assert left.min() < 2.1 and left.max() > 3.9  # each side varies too


def state(s: float, y: float) -> np.ndarray:
    x = np.zeros(NX)
    x[IX_S], x[IX_Y], x[IX_VX] = s, y, 6.0
    return x


def test_env_off_road_test_follows_the_edges(track):
    env = gym.make(ENV_ID, scenario="lap", track=track)
    assert env.unwrapped.track is track
    table = track.table()  # the table the env steps on (cached)
    half = 0.5 * track.road_width
    no_gaps = np.zeros(0)
    for s in np.linspace(0.0, track.length, 37):
        left, right = (float(w) for w in track.half_widths(s))
        for y, expected in ((left - 0.02, RUNNING), (left + 0.02, OFF_ROAD),
                            (-right + 0.02, RUNNING), (-right - 0.02, OFF_ROAD)):
            x = state(s, y)
            x[2] = float(track.heading(s))  # psi along the road
            assert status_of(x, no_gaps, table, half) == expected, (s, y)


def test_env_ends_off_road_at_the_local_edge(track):
    env = gym.make(ENV_ID, scenario="lap", track=track, v_ref=6.0)
    env.reset(seed=0)
    info = {}
    previous = None
    for _ in range(400):
        _, _, terminated, truncated, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
        if terminated or truncated:
            break
        previous = info["state"]
    assert info["termination"] == "off_road"
    x = info["state"]
    left_end, _ = track.half_widths(x[IX_S])
    left_before, _ = track.half_widths(previous[IX_S])
    assert x[IX_Y] > left_end and previous[IX_Y] <= left_before


def test_planner_bounds_follow_the_widths(track):
    env = gym.make(ENV_ID, scenario="lap", track=track)
    context = PolicyContext.from_env(env)
    assert context.track.table() is track.table()  # the policy's table carries the widths
    cp = CostWeights().kernel(default_vehicle(), (track.bound_low, track.bound_high))
    s = np.linspace(0.0, 2 * track.length, 501)
    low, high = track.bounds(s)
    got = np.array([lateral_bounds(track.table(), si, cp) for si in s])
    # to the 5 cm table's linear interpolation of the knots' piecewise-linear widths
    np.testing.assert_allclose(got[:, 0], low, atol=1e-3)
    np.testing.assert_allclose(got[:, 1], high, atol=1e-3)
    left, right = track.half_widths(s)
    np.testing.assert_allclose(high, left - 1.0, atol=1e-9)  # the 1 m margin, everywhere
    np.testing.assert_allclose(low, -(right - 1.0), atol=1e-9)


@pytest.mark.slow
def test_ga_mpc_laps_the_varying_road_at_6_mps_on_the_road(track):
    spec = EpisodeSpec("ga-mpc", "lap", 6.0, 0.7, 0)
    env = gym.make(ENV_ID, **{**spec.env_kwargs(), "track": track})
    policy = GaMpcPolicy(PolicyContext.from_env(env))
    result = run_episode(env, policy, 0, spec=spec, record_plans=False)
    assert result.metrics["termination"] == "lap_complete"
    s, y = result.states[:, IX_S], result.states[:, IX_Y]
    left, right = track.half_widths(s)
    assert (y < left).all() and (y > -right).all()
    low, high = track.bounds(s)
    assert (y < high).all() and (y > low).all()
