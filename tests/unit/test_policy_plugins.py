"""Policies of other packages: entry points of ``ga_drive.policies`` and ``MODULE:FACTORY``.

Each test writes a test-only package into tmp_path (a module and a ``*.dist-info`` folder
with ``entry_points.txt``, what ``pip install`` would write) and puts it on ``sys.path``.
The command line with two workers runs one in docs/extending.md §2 (tests/docs); on Ray in
tests/scripts/test_ray.py.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from ga_drive_env import ENV_ID
from planners.context import PolicyContext
from planners.evaluation.episode import EvalConfig
from planners.ga_mpc import GaMpcPolicy
from planners.registry import (
    ENTRY_POINT_GROUP,
    PolicySpec,
    make_policy,
    parse_policy_spec,
    policy_names,
    validate_policy_name,
)

PLUGIN = '''
from dataclasses import dataclass

import numpy as np

from planners.registry import PolicyEntry


class Coast:
    def __init__(self, steer):
        self.action = np.array([steer, 0.0])

    def reset(self, *, seed=None):
        pass

    def act(self, obs, info):
        return self.action.copy()


def make(context, steer=0.0):
    if not -1.0 <= steer <= 1.0:
        raise ValueError(f"steer must be in [-1, 1], got {steer}")
    return Coast(steer)


@dataclass(frozen=True)
class CoastConfig:
    steer: float = 0.0

    def __post_init__(self):
        if not -1.0 <= self.steer <= 1.0:
            raise ValueError(f"CoastConfig.steer must be in [-1, 1], got {self.steer}")


ENTRY = PolicyEntry(lambda context, config: Coast(config.steer), lambda: CoastConfig)
NOT_A_POLICY = 3
'''


def write_plugin(folder: Path, module: str, entry_points: dict[str, str]) -> Path:
    """The package ``module`` (:data:`PLUGIN`) and its metadata naming ``entry_points``."""
    (folder / f"{module}.py").write_text(PLUGIN)
    dist_info = folder / f"{module}-0.1.dist-info"
    dist_info.mkdir()
    (dist_info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {module}\nVersion: 0.1\n")
    lines = "".join(f"{name} = {target}\n" for name, target in entry_points.items())
    (dist_info / "entry_points.txt").write_text(f"[{ENTRY_POINT_GROUP}]\n{lines}")
    return folder


@pytest.fixture
def plugin(tmp_path, monkeypatch, request):
    """A plugin module of a name of its own per test, installed on sys.path."""
    module = f"coast_{request.node.name.split('[')[0][-20:]}"
    write_plugin(tmp_path, module, {
        "plugin-coast": f"{module}:make", "plugin-coast-entry": f"{module}:ENTRY",
        "plugin-broken": f"{module}:NOT_A_POLICY", "plugin-missing": f"{module}_gone:make",
        "ga-mpc": f"{module}:make"})
    monkeypatch.syspath_prepend(str(tmp_path))
    return module


@pytest.fixture(scope="module")
def env():
    env = gym.make(ENV_ID, time_limit=1.0)
    yield env
    env.close()


def first_action(policy, env) -> np.ndarray:
    obs, info = env.reset(seed=0)
    policy.reset(seed=0)
    return policy.act(obs, info)


def test_an_entry_point_factory_is_a_policy_by_name(plugin, env):
    ctx = PolicyContext.from_env(env)
    names = policy_names()
    assert "plugin-coast" in names and "plugin-coast-entry" in names
    assert names.count("ga-mpc") == 1  # ours is never replaced
    assert isinstance(make_policy("ga-mpc", ctx), GaMpcPolicy)
    np.testing.assert_array_equal(first_action(make_policy("plugin-coast", ctx), env), [0, 0])
    by_string = make_policy("plugin-coast:steer=0.25", ctx)
    by_keyword = make_policy("plugin-coast", ctx, steer=0.25)
    np.testing.assert_array_equal(first_action(by_string, env), [0.25, 0.0])
    np.testing.assert_array_equal(first_action(by_keyword, env), [0.25, 0.0])


def test_a_factorys_options_are_checked_against_its_signature(plugin):
    with pytest.raises(ValueError, match=r"'plugin-coast' does not take these options .*"
                                         r"allowed: steer"):
        validate_policy_name("plugin-coast:stear=0.25")
    with pytest.raises(ValueError, match="given twice"):
        make_policy("plugin-coast:steer=0.1", None, steer=0.2)


def test_an_entry_point_policy_entry_checks_its_config_dataclass(plugin, env):
    ctx = PolicyContext.from_env(env)
    policy = make_policy("plugin-coast-entry:steer=-0.5", ctx)
    np.testing.assert_array_equal(first_action(policy, env), [-0.5, 0.0])
    with pytest.raises(ValueError, match=r"CoastConfig\.steer must be in \[-1, 1\], got 2"):
        validate_policy_name("plugin-coast-entry:steer=2")
    with pytest.raises(ValueError, match=r"CoastConfig\.steer must be float, got 'left'"):
        validate_policy_name("plugin-coast-entry:steer=left")
    with pytest.raises(ValueError, match="has no option 'stear'; allowed: steer"):
        validate_policy_name("plugin-coast-entry:stear=1")


def test_module_colon_factory_names_a_policy_by_where_it_is(plugin, env):
    ctx = PolicyContext.from_env(env)
    spec = parse_policy_spec(f"{plugin}:make:steer=0.5")
    assert spec == PolicySpec(f"{plugin}:make", options={"steer": 0.5})
    assert str(spec) == f"{plugin}:make:steer=0.5"
    np.testing.assert_array_equal(first_action(make_policy(str(spec), ctx), env), [0.5, 0.0])
    np.testing.assert_array_equal(first_action(make_policy(f"{plugin}:ENTRY:steer=0.5", ctx),
                                               env), [0.5, 0.0])
    config = EvalConfig(policies=(f"{plugin}:make:steer=0.5", "plugin-coast"))
    assert [e.policy for e in config.episodes()] == [f"{plugin}:make:steer=0.5", "plugin-coast"]


@pytest.mark.parametrize(("text", "match"), [
    ("plugin-broken", r"entry point 'plugin-broken' .* must be a planners.registry.PolicyEntry "
                      r"or a factory"),
    ("plugin-missing", r"entry point 'plugin-missing' .* cannot be loaded: ModuleNotFoundError"),
    ("no_such_module_here:make", r"policy 'no_such_module_here:make' cannot be loaded"),
    ("{plugin}:nothing", r"cannot be loaded: AttributeError"),
    ("teleport:n_pop=3", r"policy must be one of \['ga-mpc', .*'plugin-coast'.* or "
                         r"MODULE:FACTORY, got 'teleport:n_pop=3'"),
])
def test_a_policy_that_cannot_be_had_is_an_error_naming_it(plugin, text, match):
    with pytest.raises(ValueError, match=match):
        validate_policy_name(text.format(plugin=plugin))


def test_an_eval_config_names_the_field_of_a_bad_plugin_policy(plugin):
    with pytest.raises(ValueError, match=r"^EvalConfig\.policies: entry point 'plugin-broken'"):
        EvalConfig(policies=("plugin-broken",))
