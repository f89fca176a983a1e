import json

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from ga_drive_env import ENV_ID  # noqa: E402
from planners import PolicyContext, make_policy  # noqa: E402
from planners.evaluation.episode import run_episode  # noqa: E402
from planners.rl.sb3 import Sb3Policy, TrainConfig, shipped_model_path  # noqa: E402
from scripts import train_rl  # noqa: E402


def test_training_smoke_run_writes_a_loadable_model(tmp_path):
    assert train_rl.main(["--timesteps", "2048", "--n-envs", "2", "--n-steps", "512",
                          "--eval-freq", "2048", "--n-eval-episodes", "1",
                          "--checkpoint-freq", "1024",
                          "--out", str(tmp_path), "--quiet"]) == 0
    for name in ("best_model.zip", "final_model.zip", "config.json", "learning_curve.png",
                 "training.json"):
        assert (tmp_path / name).exists(), name
    cfg = json.loads((tmp_path / "config.json").read_text())
    assert cfg["total_timesteps"] == 2048 and cfg["extra"]["command"].startswith("ga-drive-train")
    assert list((tmp_path / "monitor").glob("*.monitor.csv"))
    env = gym.make(ENV_ID, scenario="lap", v_ref=8.0, time_limit=2.0)
    policy = Sb3Policy.load(tmp_path / "best_model.zip", PolicyContext.from_env(env))
    result = run_episode(env, policy, seed=0)
    assert result.termination in ("time_limit", "off_road", "loss_of_control")
    assert np.all(np.abs(result.inputs) <= [1.0, 5000.0])


def test_invalid_training_config_names_the_field():
    with pytest.raises(ValueError, match="algorithm"):
        TrainConfig(algorithm="dqn")
    with pytest.raises(ValueError, match="n_envs"):
        TrainConfig(n_envs=0)


def test_missing_model_file_is_a_clear_error(tmp_path):
    env = gym.make(ENV_ID)
    with pytest.raises(ValueError, match="does not exist"):
        make_policy(f"ppo:{tmp_path / 'nothing.zip'}", PolicyContext.from_env(env))


@pytest.mark.skipif(not shipped_model_path().exists(), reason="no shipped model yet")
def test_shipped_model_drives_deterministically():
    env = gym.make(ENV_ID, scenario="lap", v_ref=8.0, time_limit=10.0)
    policy = make_policy("ppo", PolicyContext.from_env(env))
    a = run_episode(env, policy, seed=1)
    b = run_episode(env, policy, seed=1)
    np.testing.assert_array_equal(a.states, b.states)
    assert a.metrics["closed_loop_cost"] == b.metrics["closed_loop_cost"]
