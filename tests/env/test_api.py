import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from ga_drive_env import ENV_ID, EllipseObstacle
from ga_drive_env.info import TERMINATION_REASONS, TRUNCATION_REASONS
from ga_drive_env.state import IX_S, IX_Y


def make(**kw):
    return gym.make(ENV_ID, **kw)


def test_gymnasium_checker_passes():
    env = make(scenario="traffic")
    check_env(env.unwrapped, skip_render_check=True)


def test_sb3_checker_passes():
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    sb3_checker.check_env(make(scenario="parked").unwrapped, warn=True)


def test_registered_with_module_prefix_too():
    env = gym.make("ga_drive_env:GaDrive/UrbanLap-v0")
    assert env.unwrapped.track.name == "urban_lap"


def rollout(env, seed, n=60):
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    out = [obs]
    for _ in range(n):
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        out.append(np.concatenate([obs, [r], info["state"]]))
        if term or trunc:
            break
    return out


def test_same_seed_same_episode_with_randomised_starts():
    env = make(scenario="traffic", randomize=True)
    a, b = rollout(env, 7), rollout(env, 7)
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    c = rollout(env, 8)
    assert not np.array_equal(a[0], c[0])


def test_step_returns_sb3_friendly_types():
    env = make()
    obs, info = env.reset(seed=0)
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    obs, r, term, trunc, info = env.step(np.zeros(2, dtype=np.float32))
    assert type(r) is float and type(term) is bool and type(trunc) is bool
    assert info["state"].shape == (8,) and info["obstacles"].shape == (0, 7)
    assert set(info["reward_terms"]) == {"progress", "cost", "terminal"}
    assert r == pytest.approx(sum(info["reward_terms"].values()))


def test_info_carries_truth_and_obstacles():
    env = make(scenario="traffic")
    _, info = env.reset(seed=0)
    assert info["obstacles"].shape == (3, 7)
    np.testing.assert_allclose(info["obstacles"][:, 1], [-1.3, 1.3, -1.3])
    assert info["v_ref"] == 8.0 and info["termination"] is None
    _, _, _, _, info = env.step(np.zeros(2))
    # obstacles move at constant speed along the road
    np.testing.assert_allclose(info["obstacles"][:, 0], [25.0 + 0.15, 100.0 + 0.1, 108.0 + 0.15])


def test_full_left_leaves_the_road():
    env = make(v_ref=8.0)
    env.reset(seed=0)
    for _ in range(400):
        _, r, term, trunc, info = env.step(np.array([1.0, 0.0]))
        if term or trunc:
            break
    assert term and info["termination"] == "off_road"
    assert info["reward_terms"]["terminal"] < 0
    assert abs(info["state"][IX_Y]) > 2.75


def test_driving_straight_into_the_parked_car_collides():
    env = make(scenario="parked", v_ref=8.0)
    env.reset(seed=0)
    for _ in range(400):
        _, _, term, trunc, info = env.step(np.zeros(2))
        if term or trunc:
            break
    assert term and info["termination"] == "collision"
    assert info["min_clearance"] < 0
    assert 85.0 < info["state"][IX_S] < 95.0  # nose reaches the parked car's tail at ~91 m


def test_time_limit_truncates_with_its_reason():
    env = make(time_limit=1.0)
    env.reset(seed=0)
    steps = 0
    for _ in range(100):
        _, _, term, trunc, info = env.step(np.zeros(2))
        steps += 1
        if term or trunc:
            break
    assert trunc and not term and info["termination"] == "time_limit" and steps == 20


def test_termination_reasons_are_documented():
    assert set(TERMINATION_REASONS) == {"collision", "off_road", "loss_of_control"}
    assert set(TRUNCATION_REASONS) == {"lap_complete", "time_limit"}


@pytest.mark.parametrize("bad", [np.array([np.nan, 0.0]), np.array([0.0, np.inf])])
def test_non_finite_action_raises(bad):
    env = make()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(bad)


def test_wrong_action_shape_raises():
    env = make()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3))


@pytest.mark.parametrize("kw, field", [
    ({"scenario": "highway"}, "scenario"),
    ({"mu": 0.0}, "mu"),
    ({"mu": -0.2}, "mu"),
    ({"v_ref": -1.0}, "v_ref"),
    ({"action_mode": "torque"}, "action_mode"),
    ({"laps": 0}, "laps"),
    ({"speed": 3}, "speed"),
    ({"track": "moon"}, "track"),
    ({"obstacles": (EllipseObstacle(s=1e4, y=0.0),)}, "obstacle"),
])
def test_invalid_options_name_the_option(kw, field):
    with pytest.raises(ValueError, match=field):
        make(**kw)


def test_malformed_csv_track_names_the_file(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("x,y\n1,2\nfoo,3\n")
    with pytest.raises(ValueError, match="bad.csv"):
        make(track=str(path))


def test_csv_track_is_accepted(tmp_path):
    t = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    xy = np.column_stack([40 * np.cos(t), 25 * np.sin(t)])
    path = tmp_path / "oval.csv"
    np.savetxt(path, xy, delimiter=",", header="x,y", comments="")
    env = make(track=str(path), v_ref=5.0)
    obs, info = env.reset(seed=0)
    assert env.unwrapped.track.length == pytest.approx(2 * np.pi * np.sqrt((40**2 + 25**2) / 2),
                                                       rel=0.02)
    env.step(np.zeros(2))


def test_pickle_round_trip():
    env = make(scenario="traffic").unwrapped
    env.reset(seed=3)
    env.step(np.array([0.2, 0.1]))
    clone = pickle.loads(pickle.dumps(env))
    a = env.step(np.array([0.1, -0.3]))
    b = clone.step(np.array([0.1, -0.3]))
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[4]["state"], b[4]["state"])


def test_absolute_mode_tracks_targets_through_rate_limits():
    env = make(action_mode="absolute", v_ref=5.0)
    _, info = env.reset(seed=0)
    for _ in range(5):  # 0.25 s at 1 rad/s cannot reach 0.5 rad
        _, _, _, _, info = env.step(np.array([1.0, 0.0]))
    assert info["state"][6] == pytest.approx(0.25, abs=1e-9)


def test_rgb_array_frame_is_drawn():
    env = make(scenario="traffic", render_mode="rgb_array")
    _, info = env.reset(seed=0)
    env.unwrapped.show_plan(np.tile(info["state"], (5, 1)) + np.arange(5)[:, None])
    env.step(np.zeros(2))
    frame = env.render()
    assert frame.shape == (480, 480, 3) and frame.dtype == np.uint8
    assert frame.std() > 10  # road, edges, ego: not a blank canvas
    # blue ego ellipse in the centre of the view
    centre = frame[230:250, 230:250].reshape(-1, 3).astype(int)
    assert ((centre[:, 2] - centre[:, 0]) > 60).any()


def test_human_mode_works_headless():
    env = make(render_mode="human")
    env.reset(seed=0)
    env.step(np.zeros(2))
    env.close()


def test_plant_friction_is_not_the_planners():
    env = make(scenario="friction", mu=0.3).unwrapped
    assert env.mu == 0.3 and env.nominal_vehicle.mu == 0.7
