"""Model files are untrusted: metadata inside, weights without unpickling, clear refusals."""

from __future__ import annotations

import json
import pickle
import zipfile

import numpy as np
import pytest
from conftest import skip_without

skip_without("rl")

from planners.rl.model_file import (  # noqa: E402
    METADATA_ENTRY,
    load_policy,
    read_metadata,
    save_policy,
)
from planners.rl.policy import shipped_model_path  # noqa: E402


class _RunsCode:
    """Unpickling this writes a marker file: proof that the loader ran code from the file."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (open, (str(self.marker), "w"))


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory):
    import gymnasium as gym
    from stable_baselines3 import PPO

    from ga_drive_env.config import EnvConfig

    env = gym.make("GaDrive/UrbanLap-v0", action_mode="absolute")
    model = PPO("MlpPolicy", env, n_steps=8, batch_size=8, seed=0, device="cpu",
                policy_kwargs={"net_arch": [8, 8]})
    path = tmp_path_factory.mktemp("model") / "tiny.zip"
    save_policy(model, path, EnvConfig(action_mode="absolute"), {"note": "test"})
    return model, path


def test_saved_model_carries_its_action_mode_and_observation_inside(tiny_model):
    _, path = tiny_model
    meta = read_metadata(path)
    assert meta.action_mode == "absolute" and meta.net_arch == (8, 8)
    assert meta.observation["n_preview"] == 10 and meta.training == {"note": "test"}


def test_loaded_policy_acts_like_the_trained_one(tiny_model):
    model, path = tiny_model
    policy, _ = load_policy(path)
    obs = np.random.default_rng(0).uniform(-1, 1, (5, model.observation_space.shape[0]))
    mine, _ = policy.predict(obs.astype(np.float32), deterministic=True)
    theirs, _ = model.predict(obs.astype(np.float32), deterministic=True)
    np.testing.assert_array_equal(mine, theirs)


@pytest.mark.filterwarnings("ignore:Detected pickle protocol")
def test_a_zip_with_a_pickled_payload_is_refused_and_runs_nothing(tiny_model, tmp_path):
    _, path = tiny_model
    marker = tmp_path / "ran"
    evil = tmp_path / "evil.zip"
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(evil, "w") as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == "policy.pth":
                data = pickle.dumps(_RunsCode(marker))
            dst.writestr(item, data)
        dst.writestr("data", pickle.dumps(_RunsCode(marker)))
    with pytest.raises(ValueError, match="refused"):
        load_policy(evil)
    assert not marker.exists()


def test_an_sb3_zip_without_our_metadata_is_refused(tiny_model, tmp_path):
    model, _ = tiny_model
    plain = tmp_path / "plain.zip"
    model.save(plain)
    with pytest.raises(ValueError, match="not a ga-drive model file"):
        load_policy(plain)


@pytest.mark.parametrize("edit, message", [
    (lambda m: m.update(algorithm="dqn"), "algorithm"),
    (lambda m: m.update(net_arch=[10**6]), "net_arch"),
    (lambda m: m.update(action_mode="teleport"), "action_mode"),
    (lambda m: m["observation"].update(n_preview=2.5), "n_preview"),
    (lambda m: m.update(net_arch=[16, 16]), "do not fit"),
])
def test_bad_metadata_is_refused_naming_the_field(tiny_model, tmp_path, edit, message):
    _, path = tiny_model
    bad = tmp_path / "bad.zip"
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(bad, "w") as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == METADATA_ENTRY:
                meta = json.loads(data)
                edit(meta)
                data = json.dumps(meta).encode()
            dst.writestr(item, data)
    with pytest.raises(ValueError, match=message):
        load_policy(bad)


@pytest.mark.parametrize("content", [b"", b"not a zip at all"])
def test_a_file_that_is_not_a_zip_is_refused(tmp_path, content):
    bad = tmp_path / "model.zip"
    bad.write_bytes(content)
    with pytest.raises(ValueError, match="not a zip"):
        load_policy(bad)


def test_the_shipped_model_loads_safely():
    meta = read_metadata(shipped_model_path())
    assert meta.algorithm == "ppo"
