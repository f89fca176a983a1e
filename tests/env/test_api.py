"""The env through its public API: checkers, seeding, info, every ending, options, pickling,
rendering."""

import dataclasses
import math
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from conftest import needs_extra
from gymnasium.utils.env_checker import check_env

from ga_drive_env import ENV_ID, EllipseObstacle
from ga_drive_env.friction import FrictionProfile
from ga_drive_env.info import TERMINATION_REASONS, TRUNCATION_REASONS
from ga_drive_env.kernels.step import RUNNING, STATUS_NAMES
from ga_drive_env.render import human_window_problem
from ga_drive_env.scenarios import any_track_scenarios
from ga_drive_env.state import IX_PSI, IX_S, IX_VX, IX_VY, IX_Y
from ga_drive_env.tracks.track import Track, is_urban_lap


def make(**kw):
    return gym.make(ENV_ID, **kw)


def test_gymnasium_checker_passes():
    env = make(scenario="traffic")
    check_env(env.unwrapped, skip_render_check=True)


@needs_extra("rl")
def test_sb3_checker_passes():
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    sb3_check_env(make(scenario="parked").unwrapped, warn=True)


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
    terms = info["reward_terms"]
    assert {"progress", "terminal"} <= set(terms)
    assert all(type(v) is float for v in terms.values())
    assert r == pytest.approx(sum(terms.values()))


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


def test_lap_complete_truncates_with_its_reason():
    env = make(laps=0.05, v_ref=8.0)
    _, info = env.reset(seed=0)
    length = env.unwrapped.track.length
    for _ in range(200):
        _, _, term, trunc, info = env.step(np.zeros(2))
        if term or trunc:
            break
    assert trunc and not term and info["termination"] == "lap_complete"
    # the first step past 5 % of the lap: less than one step (0.05 s x 8 m/s) beyond it
    assert 0.05 * length <= info["progress"] < 0.05 * length + 0.5


def heading_error(track, state) -> float:
    """|psi - theta_c(s)| wrapped to [0, pi] [rad], from the exact spline."""
    return abs(math.remainder(state[IX_PSI] - float(track.heading(state[IX_S])), 2 * math.pi))


def test_turning_round_on_a_wide_road_is_loss_of_control(wide_road_track):
    """Full left lock at 8 m/s on a road 80 m wide: the car turns round without leaving the
    road and the episode ends the first step its heading error passes 90 deg.

    This car understeers: held inputs on the 5.5 m urban road leave it before it spins
    (sideslip stays below 10 deg here), so the road is widened to let the heading go.
    """
    env = make(track=wide_road_track, v_ref=8.0)
    env.reset(seed=0)
    errors = []
    for _ in range(200):
        _, _, term, trunc, info = env.step(np.array([1.0, 0.0]))
        errors.append(heading_error(wide_road_track, info["state"]))
        if term or trunc:
            break
    x = info["state"]
    assert term and not trunc and info["termination"] == "loss_of_control"
    assert errors[-1] > 0.5 * math.pi >= max(errors[:-1])
    assert abs(x[IX_Y]) < 0.5 * wide_road_track.road_width  # not off_road
    assert math.hypot(x[IX_VX], x[IX_VY]) > 2.0  # still moving: not creeping at rest
    assert info["reward_terms"]["terminal"] < 0


def test_every_kernel_status_is_a_documented_termination_reason():
    """The env names a terminated episode ``STATUS_NAMES[status]``: each name is one of
    TERMINATION_REASONS and each reason has a status, so no ending goes unnamed."""
    assert STATUS_NAMES[RUNNING] is None
    assert set(STATUS_NAMES) - {None} == set(TERMINATION_REASONS)
    assert len(STATUS_NAMES) == len(TERMINATION_REASONS) + 1
    assert not set(TERMINATION_REASONS) & set(TRUNCATION_REASONS)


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


@pytest.mark.parametrize(("scenario", "layout"), [
    ("parked", "1 obstacle"), ("traffic", "3 obstacle"), ("wet_patch", "2 friction patch")])
def test_urban_lap_layouts_are_refused_on_another_track(wide_road_track, scenario, layout):
    with pytest.raises(ValueError, match=rf"^EnvConfig\.scenario '{scenario}' places its "
                       rf"{layout}.* laid out for the urban lap, not for the track 'wide_circle'"
                       rf".*one of \['lap', 'friction'\].*got scenario='{scenario}'$"):
        make(track=wide_road_track, scenario=scenario)


def test_another_track_takes_scenarios_without_layout_or_with_the_callers(wide_road_track):
    assert any_track_scenarios() == ("lap", "friction")
    for scenario in any_track_scenarios():
        make(track=wide_road_track, scenario=scenario).reset(seed=0)
    own = (EllipseObstacle(name="mine", s=60.0, y=1.0, v_s=2.0),)
    _, info = make(track=wide_road_track, scenario="traffic", obstacles=own).reset(seed=0)
    np.testing.assert_allclose(info["obstacles"][:, :2], [[60.0, 1.0]])
    make(track=wide_road_track, scenario="wet_patch", mu=FrictionProfile(base=0.7)).reset(seed=0)
    # the urban lap under another name and road width is still the urban lap's centreline
    renamed = dataclasses.replace(Track.urban_lap(), name="renamed", road_width=6.0)
    assert is_urban_lap(renamed) and not is_urban_lap(wide_road_track)
    _, info = make(track=renamed, scenario="traffic").reset(seed=0)
    assert info["obstacles"].shape == (3, 7)


def run_zero_actions(env, seed=0):
    """(obs, reward, terminated, truncated, termination) of each step until the end."""
    env.reset(seed=seed)
    steps = []
    while True:
        obs, r, term, trunc, info = env.step(np.zeros(2))
        steps.append((obs.tobytes(), r, term, trunc, info["termination"]))
        if term or trunc:
            return steps


@pytest.mark.parametrize("options", [
    {"time_limit": 0.15}, {"time_limit": 7.3}, {"time_limit": 12.345},
    {"laps": 0.01},  # the default limit: twice the lap time at max(v_ref, 1 m/s) plus 30 s
])
def test_spec_max_episode_steps_is_the_step_the_time_limit_truncates(options):
    env = make(v_ref=0.0, **options)  # standing still: only the time limit ends the episode
    assert gym.spec(ENV_ID).max_episode_steps is None  # the registry has none: it depends
    limit = env.spec.max_episode_steps
    assert env.unwrapped.spec.max_episode_steps == limit == env.unwrapped.max_episode_steps
    own = run_zero_actions(env)
    assert len(own) == limit and own[-1][2:] == (False, True, "time_limit")
    assert limit * env.unwrapped.dt == pytest.approx(env.unwrapped.time_limit, abs=0.05)
    # a TimeLimit built from the spec truncates at the same step, with the env's info
    remade = gym.make(env.spec)
    assert isinstance(remade, gym.wrappers.TimeLimit) and remade.spec.max_episode_steps == limit
    assert run_zero_actions(remade) == own


def test_spec_max_episode_steps_with_a_v_ref_range_is_the_longest_episode():
    drawn = make(v_ref_range=(6.0, 9.0))
    assert drawn.spec.max_episode_steps == make(v_ref=6.0).spec.max_episode_steps
    assert make(v_ref=9.0).spec.max_episode_steps < drawn.spec.max_episode_steps
    for seed in range(3):
        drawn.reset(seed=seed)
        assert drawn.unwrapped.time_limit <= drawn.spec.max_episode_steps * drawn.unwrapped.dt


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


def human_window_warnings(caught) -> list[str]:
    return [str(w.message) for w in caught if issubclass(w.category, UserWarning)
            and "render_mode='human' shows no window" in str(w.message)]


def test_human_mode_without_a_display_warns_once_and_closes_its_window(monkeypatch):
    plt = pytest.importorskip("matplotlib.pyplot")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    before = set(plt.get_fignums())
    env = make(render_mode="human")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        obs, _ = env.reset(seed=0)
        obs, _, _, _, _ = env.step(np.zeros(2))
        assert env.render() is None  # human mode draws into its window and returns nothing
        env.reset(seed=1)
    (message,) = human_window_warnings(caught)  # once, not at every frame
    assert "no DISPLAY or WAYLAND_DISPLAY is set" in message
    assert "render_mode='rgb_array'" in message and "gymnasium.wrappers.RecordVideo" in message
    assert env.observation_space.contains(obs)
    assert len(set(plt.get_fignums()) - before) == 1
    env.close()
    assert set(plt.get_fignums()) == before


def test_human_mode_on_a_non_interactive_backend_warns_naming_it(monkeypatch):
    plt = pytest.importorskip("matplotlib.pyplot")
    plt.switch_backend("agg")
    monkeypatch.setenv("DISPLAY", ":0")
    env = make(render_mode="human")
    with pytest.warns(UserWarning, match=r"matplotlib's backend is 'agg', which opens no window\. "
                                         r"Use render_mode='rgb_array'") as caught:
        env.reset(seed=0)
    assert "DISPLAY" not in str(caught[0].message)
    env.close()


@pytest.mark.parametrize(("backend", "environ", "platform", "problem"), [
    ("agg", {}, "linux", "backend is 'agg', which opens no window (no DISPLAY or WAYLAND"),
    ("pdf", {"DISPLAY": ":0"}, "linux", "backend is 'pdf', which opens no window"),
    ("TkAgg", {}, "linux", "no DISPLAY or WAYLAND_DISPLAY is set for matplotlib's 'TkAgg'"),
    ("QtAgg", {"DISPLAY": ""}, "linux", "no DISPLAY or WAYLAND_DISPLAY is set"),
    ("TkAgg", {"DISPLAY": ":0"}, "linux", None),
    ("QtAgg", {"WAYLAND_DISPLAY": "wayland-0"}, "linux", None),
    ("macosx", {}, "darwin", None),
    ("TkAgg", {}, "win32", None),
    ("module://matplotlib_inline.backend_inline", {}, "linux", None),  # a notebook's
])
def test_human_window_problem(backend, environ, platform, problem):
    found = human_window_problem(backend, environ, platform)
    assert found is None if problem is None else problem in found


def test_plant_friction_is_not_the_planners():
    env = make(scenario="friction", mu=0.3).unwrapped
    assert env.mu == 0.3 and env.nominal_vehicle.mu == 0.7


def test_step_after_the_end_raises_until_reset():
    env = gym.make("GaDrive/UrbanLap-v0", time_limit=0.1)
    env.reset(seed=0)
    env.step(np.zeros(2, np.float32))
    _, _, terminated, truncated, info = env.step(np.zeros(2, np.float32))
    assert truncated and info["termination"] == "time_limit"
    with pytest.raises(RuntimeError, match="after the episode ended"):
        env.unwrapped.step(np.zeros(2, np.float32))
    env.reset(seed=0)
    env.step(np.zeros(2, np.float32))


def test_an_obstacle_on_the_ego_at_reset_is_a_clear_error():
    from ga_drive_env.obstacles import EllipseObstacle

    env = gym.make("GaDrive/UrbanLap-v0", obstacles=(EllipseObstacle(s=1.0, y=0.0, name="x"),))
    with pytest.raises(ValueError, match=r"obstacle 0 \(x\) overlaps the ego"):
        env.reset(seed=0)


def test_reset_options_are_refused_not_ignored():
    env = gym.make("GaDrive/UrbanLap-v0")
    with pytest.raises(ValueError, match="reset options"):
        env.reset(seed=0, options={"v_ref": 5.0})
    env.reset(seed=0, options={})


def test_bad_render_mode_names_it():
    from ga_drive_env.env import UrbanLapEnv

    with pytest.raises(ValueError, match="render_mode"):
        UrbanLapEnv(render_mode=5)
