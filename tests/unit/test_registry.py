"""Policy strings and options (planners.registry), and the one action guard (planners.guard)."""

import gymnasium as gym
import numpy as np
import pytest
from conftest import skip_without

from ga_drive_env import ENV_ID
from ga_drive_env.action import MODE_ABSOLUTE, input_rates
from ga_drive_env.state import IX_DELTA, IX_TAU
from planners.context import PolicyContext
from planners.guard import ActionGuard, guard_action, hold_action
from planners.registry import (
    POLICIES,
    POLICY_EXTRAS,
    PolicySpec,
    make_policy,
    parse_policy_spec,
    policy_config,
    validate_policy_name,
)


@pytest.fixture(scope="module")
def env():
    env = gym.make(ENV_ID, scenario="parked", v_ref=8.0)
    yield env
    env.close()


@pytest.fixture(scope="module")
def ctx(env):
    return PolicyContext.from_env(env)


# ------------------------------------------------------------------ options


@pytest.mark.parametrize(("name", "options"), [
    ("ga-mpc", {"n_pop": 30, "n_gen": 2}),
    ("mppi", {"n_samples": 40, "temperature": 0.1}),
    ("pure-pursuit", {"lookahead_time": 1.2, "kp": 250.0}),
])
def test_options_reach_the_config_in_keyword_and_string_form(ctx, name, options):
    by_keyword = make_policy(name, ctx, **options)
    text = f"{name}:" + ",".join(f"{k}={v}" for k, v in options.items())
    by_string = make_policy(text, ctx)
    for key, value in options.items():
        assert getattr(by_keyword.config, key) == value
    assert by_string.config == by_keyword.config
    assert policy_config(text) == by_keyword.config


def test_no_options_give_the_default_config(ctx):
    from planners.ga_mpc import GAConfig

    assert make_policy("ga-mpc", ctx).config == GAConfig()


def test_string_values_are_typed_and_ints_widen_for_float_fields():
    spec = parse_policy_spec("ga-mpc:n_pop=100,var=0.2,mut_range=1e-1,shift_previous=TRUE")
    assert spec == PolicySpec("ga-mpc", options={"n_pop": 100, "var": 0.2, "mut_range": 0.1,
                                                  "shift_previous": True})
    assert type(spec.options["n_pop"]) is int
    config = policy_config("pure-pursuit:lookahead_time=1")
    assert config.lookahead_time == 1.0 and type(config.lookahead_time) is float
    assert str(spec) == "ga-mpc:n_pop=100,var=0.2,mut_range=0.1,shift_previous=true"
    assert parse_policy_spec(str(spec)) == spec


def test_sb3_path_is_taken_verbatim():
    spec = validate_policy_name("sac:runs/lr=3e-4,x:y/model.zip")
    assert spec == PolicySpec("sac", path="runs/lr=3e-4,x:y/model.zip")
    assert policy_config(spec) is None
    assert validate_policy_name("ppo") == PolicySpec("ppo")


def test_tuple_fields_are_set_from_python(ctx):
    policy = make_policy("ga-mpc", ctx, input_limits=(0.5, 4000.0))
    assert policy.config.input_limits == (0.5, 4000.0)


@pytest.mark.parametrize(("text", "match"), [
    ("ga-mpc:n_popp=3", r"policy 'ga-mpc' has no option 'n_popp'; allowed: .*n_pop, n_gen"),
    ("pure-pursuit:lookahead=1", r"'pure-pursuit' has no option 'lookahead'; .*lookahead_time"),
    ("ga-mpc:n_pop=5", r"GAConfig\.n_pop must be an integer >= 12, got 5"),
    ("mppi:temperature=-1", r"MPPIConfig\.temperature must be finite and > 0"),
    ("pure-pursuit:lookahead_time=0", r"PurePursuitConfig\.lookahead_time must be > 0"),
    ("ga-mpc:n_pop=12.5", r"GAConfig\.n_pop must be int, got 12\.5"),
    ("ga-mpc:var=big", r"GAConfig\.var must be float, got 'big'"),
    ("ga-mpc:shift_previous=1", r"GAConfig\.shift_previous must be bool, got 1"),
    ("pure-pursuit:kp=true", r"PurePursuitConfig\.kp must be float, got True"),
    ("mppi:sigma=3", r"MPPIConfig\.sigma is a tuple\[float, float\] and cannot be set"),
    ("ga-mpc:n_pop", r"option 'n_pop' is not field=value"),
    ("ga-mpc:n_pop=", r"option 'n_pop=' is not field=value"),
    ("ga-mpc:=30", r"option '=30' is not field=value"),
    ("ga-mpc:", r"option '' is not field=value"),
    ("ga-mpc:n_pop=30,,n_gen=2", r"option '' is not field=value"),
    ("ga-mpc:n_pop=30,n_pop=40", r"option 'n_pop' is given twice"),
    ("ppo:", r"ppo:PATH needs the path"),
    ("teleport:n_pop=3", r"policy must be one of \['ga-mpc', 'mppi'"),
])
def test_bad_policy_strings_raise_naming_the_field(text, match):
    with pytest.raises(ValueError, match=match):
        validate_policy_name(text)


def test_keyword_errors_name_the_field(ctx):
    with pytest.raises(ValueError, match="has no option 'n_popp'"):
        make_policy("ga-mpc", ctx, n_popp=30)
    with pytest.raises(ValueError, match=r"GAConfig\.n_gen must be an integer >= 1"):
        make_policy("ga-mpc", ctx, n_gen=0)
    with pytest.raises(ValueError, match="option 'n_pop' is given twice"):
        make_policy("ga-mpc:n_pop=30", ctx, n_pop=40)
    with pytest.raises(ValueError, match="takes no options"):
        make_policy("ppo", ctx, n_pop=30)


# ------------------------------------------------------------------ the guard


def test_guard_passes_finite_actions_as_float64():
    a = np.array([0.25, -0.5], dtype=np.float32)
    out = guard_action(a, np.zeros(2))
    assert out.dtype == np.float64 and out.shape == (2,)
    np.testing.assert_array_equal(out, a.astype(np.float64))  # float32 widens exactly
    b = np.array([0.1234567890123, -0.5])
    np.testing.assert_array_equal(guard_action(b, np.zeros(2)), b)  # no rounding


def test_guard_clips_out_of_range_actions():
    np.testing.assert_array_equal(guard_action([1.5, -3.0], np.zeros(2)), [1.0, -1.0])
    np.testing.assert_array_equal(guard_action([np.float32(0.5), -1.0], np.zeros(2)),
                                  [0.5, -1.0])


@pytest.mark.parametrize("bad", [[np.nan, 0.2], [0.2, np.inf], [-np.inf, np.nan]])
def test_guard_replaces_a_non_finite_action_by_the_fallback(bad):
    np.testing.assert_array_equal(guard_action(bad, np.array([0.3, -0.4])), [0.3, -0.4])
    calls = []
    fallback = lambda: calls.append(1) or np.array([0.1, 0.2])  # noqa: E731
    np.testing.assert_array_equal(guard_action(bad, fallback), [0.1, 0.2])
    guard_action([0.0, 0.0], fallback)
    assert calls == [1]  # called only when needed


@pytest.mark.parametrize("bad", [np.zeros(3), np.zeros((1, 2)), np.float64(0.0)])
def test_guard_rejects_a_wrong_shape(bad):
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        guard_action(bad, np.zeros(2))


def test_guard_rejects_a_non_finite_fallback():
    with pytest.raises(ValueError, match="fallback"):
        guard_action([np.nan, 0.0], [np.nan, 0.0])


def test_hold_action_commands_zero_input_rates(ctx, env):
    _, info = env.reset(seed=0)
    state = info["state"].copy()
    state[IX_DELTA], state[IX_TAU] = 0.1, 200.0
    np.testing.assert_array_equal(hold_action(state, ctx), [0.0, 0.0])  # rate mode
    absolute = PolicyContext(track=ctx.track, vehicle=ctx.vehicle, dt=ctx.dt,
                             action_mode="absolute")
    a = hold_action(state, absolute)
    u = np.empty(2)  # what the env makes of it (its own conversion)
    input_rates(a[0], a[1], MODE_ABSOLUTE, state[IX_DELTA], state[IX_TAU], ctx.dt,
                ctx.vehicle.kernel(), u)
    np.testing.assert_allclose(u, [0.0, 0.0], atol=1e-9)
    np.testing.assert_array_equal(hold_action(np.full(8, np.nan), absolute), [0.0, 0.0])


def test_action_guard_counts_its_interventions(ctx, env):
    _, info = env.reset(seed=0)
    guard = ActionGuard(ctx)
    for action in ([0.2, 0.3], [2.0, 0.0], [np.nan, 0.0], [0.1, -1.0]):
        out = guard(np.array(action), info["state"])
        assert np.all(np.isfinite(out)) and np.all(np.abs(out) <= 1.0)
    assert guard.stats == {"n_actions": 4.0, "n_nonfinite": 1.0, "n_clipped": 1.0}
    guard.reset()
    assert guard.stats == {"n_actions": 0.0, "n_nonfinite": 0.0, "n_clipped": 0.0}


def _buildable(name):
    if name in POLICY_EXTRAS:
        skip_without(POLICY_EXTRAS[name])
    if name == "ppo":
        from planners.rl.policy import shipped_model_path

        if not shipped_model_path().exists():
            pytest.skip("no shipped model")


class SpyGuard:
    """Stands in for a policy's guard: records the call and returns a marked action."""

    def __init__(self):
        self.seen = []
        self.out = np.array([0.123, -0.456])

    def reset(self):
        self.seen.clear()

    def __call__(self, action, state):
        self.seen.append(np.asarray(action))
        return self.out


@pytest.mark.parametrize("name", list(POLICIES))
def test_every_registered_policy_returns_its_guards_action(name, ctx, env):
    _buildable(name)
    policy = make_policy(name, ctx)
    assert isinstance(policy.guard, ActionGuard)
    obs, info = env.reset(seed=0)
    policy.reset(seed=0)
    policy.act(obs, info)
    assert policy.guard.stats["n_actions"] == 1.0
    policy.reset(seed=0)
    assert policy.guard.stats["n_actions"] == 0.0
    policy.guard = spy = SpyGuard()
    assert policy.act(obs, info) is spy.out
    assert len(spy.seen) == 1 and spy.seen[0].shape == (2,)
