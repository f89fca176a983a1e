import json

import gymnasium as gym
import numpy as np
import pytest
from conftest import skip_without

skip_without("rl")

from ga_drive_env import ENV_ID  # noqa: E402
from planners import PolicyContext, make_policy  # noqa: E402
from planners.evaluation.episode import run_episode  # noqa: E402
from planners.rl.model_file import read_metadata  # noqa: E402
from planners.rl.policy import Sb3Policy, shipped_model_path  # noqa: E402
from planners.training.train import TrainConfig  # noqa: E402
from scripts import train_rl  # noqa: E402


def test_training_smoke_run_on_the_batched_env_writes_a_loadable_model(tmp_path):
    out = tmp_path / "run"
    assert train_rl.main(["--timesteps", "1024", "--n-envs", "4", "--n-steps", "128",
                          "--batch-size", "128", "--eval-freq", "512", "--out", str(out),
                          "--quiet"]) == 0
    for name in ("best_model.zip", "final_model.zip", "learning_curve.png", "training.json",
                 "evaluations.npz"):
        assert (out / name).exists(), name
    meta = read_metadata(out / "best_model.zip")
    assert meta.action_mode == "absolute"
    assert meta.training["config"]["n_envs"] == 4
    assert meta.training["config"]["extra"]["command"].startswith("ga-drive-train")
    assert json.loads((out / "training.json").read_text())["timesteps"] >= 1024
    env = gym.make(ENV_ID, scenario="lap", v_ref=8.0, time_limit=2.0)
    policy = Sb3Policy.load(out / "best_model.zip", PolicyContext.from_env(env))
    result = run_episode(env, policy, seed=0)
    assert result.termination in ("time_limit", "off_road", "loss_of_control")
    assert np.all(np.abs(result.inputs) <= [1.0, 5000.0])


def test_training_refuses_an_existing_output_folder(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        train_rl.main(["--timesteps", "1024", "--out", str(tmp_path)])
    assert exc.value.code == 2 and "exists" in capsys.readouterr().err


@pytest.mark.parametrize("kwargs, field", [
    ({"algorithm": "dqn"}, "algorithm"), ({"n_envs": 0}, "n_envs"),
    ({"scenarios": ("moon",)}, "scenarios"), ({"mus": (0.0,)}, "mus"),
    ({"total_timesteps": 2.5}, "total_timesteps"), ({"normalize_reward": 1}, "normalize_reward")])
def test_invalid_training_config_names_the_field(kwargs, field):
    with pytest.raises((TypeError, ValueError), match=field):
        TrainConfig(**kwargs)


def test_training_cars_cycle_scenarios_and_frictions():
    cars = TrainConfig(n_envs=5, scenarios=("lap", "course"), mus=(0.7, 0.4)).car_options()
    assert [c["mu"] for c in cars] == [0.7, 0.4, 0.7, 0.4, 0.7]
    assert [c["scenario"] for c in cars] == ["lap", "course", "lap", "course", "lap"]


def test_missing_model_file_is_a_clear_error(tmp_path):
    env = gym.make(ENV_ID)
    with pytest.raises(ValueError, match="does not exist"):
        make_policy(f"ppo:{tmp_path / 'nothing.zip'}", PolicyContext.from_env(env))


def test_sac_prefix_on_a_ppo_file_names_the_algorithm():
    env = gym.make(ENV_ID)
    with pytest.raises(ValueError, match="holds a ppo policy"):
        make_policy(f"sac:{shipped_model_path()}", PolicyContext.from_env(env))


def test_shipped_model_drives_deterministically():
    env = gym.make(ENV_ID, scenario="lap", v_ref=8.0, time_limit=10.0)
    policy = make_policy("ppo", PolicyContext.from_env(env))
    a = run_episode(env, policy, seed=1)
    b = run_episode(env, policy, seed=1)
    np.testing.assert_array_equal(a.states, b.states)
    assert a.metrics["closed_loop_cost"] == b.metrics["closed_loop_cost"]


def test_sb3_adapter_restarts_ended_cars_with_the_terminal_observation_in_info():
    from planners.training.vec_env import Sb3BatchedEnv

    vec = Sb3BatchedEnv(2, per_env=[{"scenario": "lap"}, {"scenario": "parked"}],
                        time_limit=0.5)
    vec.seed(4)
    first = vec.reset()
    assert first.shape == (2, vec.observation_space.shape[0])
    for step in range(1, 20):  # noqa: B007 (the step count is checked after the loop)
        obs, rewards, dones, infos = vec.step(np.zeros((2, 2), np.float32))
        assert rewards.dtype == np.float32 and len(infos) == 2
        if dones.any():
            break
    assert dones.all() and step == 10  # 0.5 s of 0.05 s steps
    for i in range(2):
        assert infos[i]["TimeLimit.truncated"] and infos[i]["termination"] == "time_limit"
        assert infos[i]["terminal_observation"].shape == obs[i].shape
        assert not np.array_equal(infos[i]["terminal_observation"], obs[i])
    np.testing.assert_array_equal(obs, first)  # not randomised: the new episode starts alike


def test_running_the_shipped_policy_imports_nothing_of_training():
    import subprocess
    import sys

    code = ("import sys, gymnasium as gym, ga_drive_env\n"
            "from planners import PolicyContext, make_policy\n"
            "env = gym.make(ga_drive_env.ENV_ID, time_limit=0.2)\n"
            "make_policy('ppo', PolicyContext.from_env(env))\n"
            "print(sorted(m for m in sys.modules if m.startswith('planners.training')))\n"
            "print('planners.rl.policy' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split("\n")
    assert out[:2] == ["[]", "True"]
