"""A trained policy's file: an SB3 zip with our metadata inside, loaded without unpickling.

Trust model: a model file is untrusted input. SB3's own ``PPO.load`` unpickles the zip's
``data`` entry (cloudpickle), so a crafted file runs code on load; we never call it on a
user's file. :func:`load_policy` reads only two entries: ``ga_drive.json`` (plain JSON: the
algorithm, the network's architecture, the action mode and the observation settings the
policy was trained with) and ``policy.pth``, loaded with ``torch.load(weights_only=True)``,
which only rebuilds tensors and plain containers. The known policy class is rebuilt from
the recorded architecture and the tensors are loaded into it with ``strict=True``; anything
else (no metadata, an unknown algorithm, a layer size out of range, tensors that do not fit,
a zip too large) is refused with a ``ValueError`` naming the file.

:func:`save_policy` writes a file :func:`load_policy` accepts: SB3's ``model.save`` (so the
file stays loadable by SB3 for those who trust it) plus the ``ga_drive.json`` entry.
"""

from __future__ import annotations

import io
import json
import math
import os
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ga_drive_env.action import ACTION_MODES
from ga_drive_env.config import EnvConfig
from ga_drive_env.observation import observation_space
from planners.extras import requirement

METADATA_ENTRY = "ga_drive.json"
"""Name of our metadata entry inside the zip."""
WEIGHTS_ENTRY = "policy.pth"
"""Name of SB3's policy state dict inside the zip."""
FORMAT_VERSION = 1
"""Version of the metadata layout."""
ALGORITHMS = ("ppo", "sac")
"""Algorithms whose policies can be rebuilt."""
ACTIVATIONS = ("tanh", "relu")
"""Hidden-layer activations that can be rebuilt."""
MAX_FILE_BYTES = 256 * 2**20
"""Largest model file, and largest uncompressed entry, accepted [bytes]."""
MAX_LAYER = 4096
"""Largest hidden layer accepted [-]."""
MAX_LAYERS = 8
"""Most hidden layers accepted [-]."""
OBSERVATION_KEYS = ("n_preview", "preview_spacing", "n_obstacles_observed", "obstacle_range")
"""The EnvConfig fields that fix the observation, recorded in the metadata."""


@dataclass(frozen=True)
class PolicyMetadata:
    """What a model file says about its policy.

    Attributes:
        algorithm: ``"ppo"`` or ``"sac"``.
        net_arch: hidden layer sizes of the policy (and value) networks.
        activation: hidden-layer activation, ``"tanh"`` or ``"relu"``.
        action_mode: env action mode it was trained in (``"rate"`` or ``"absolute"``).
        observation: the observation settings (``OBSERVATION_KEYS`` of EnvConfig).
        training: free-form record of the training run (config, command, timing).
    """

    algorithm: str
    net_arch: tuple[int, ...]
    activation: str
    action_mode: str
    observation: dict[str, Any]
    training: dict[str, Any]

    def observation_size(self) -> int:
        """Length of the observation vector the policy expects."""
        return observation_space(self.observation["n_preview"],
                                 self.observation["n_obstacles_observed"]).shape[0]

    def as_json(self) -> dict:
        """The metadata entry's content."""
        return {"format": FORMAT_VERSION, "algorithm": self.algorithm,
                "net_arch": list(self.net_arch), "activation": self.activation,
                "action_mode": self.action_mode, "observation": self.observation,
                "training": self.training}


def _refuse(path: Path, why: str) -> ValueError:
    return ValueError(f"model file {str(path)!r} refused: {why}")


def parse_metadata(raw: object, path: Path) -> PolicyMetadata:
    """Validate the metadata entry's JSON; ValueError naming the file and the field."""
    if not isinstance(raw, dict):
        raise _refuse(path, f"{METADATA_ENTRY} must hold a JSON object")
    if raw.get("format") != FORMAT_VERSION:
        raise _refuse(path, f"{METADATA_ENTRY}: format must be {FORMAT_VERSION}, "
                      f"got {raw.get('format')!r}")
    if raw.get("algorithm") not in ALGORITHMS:
        raise _refuse(path, f"algorithm must be one of {ALGORITHMS}, got {raw.get('algorithm')!r}")
    arch = raw.get("net_arch")
    if not (isinstance(arch, list) and 1 <= len(arch) <= MAX_LAYERS and all(
            isinstance(n, int) and not isinstance(n, bool) and 1 <= n <= MAX_LAYER
            for n in arch)):
        raise _refuse(path, f"net_arch must be 1-{MAX_LAYERS} layer sizes in "
                      f"[1, {MAX_LAYER}], got {arch!r}")
    if raw.get("activation") not in ACTIVATIONS:
        raise _refuse(path, f"activation must be one of {ACTIVATIONS}, "
                      f"got {raw.get('activation')!r}")
    if raw.get("action_mode") not in ACTION_MODES:
        raise _refuse(path, f"action_mode must be one of {ACTION_MODES}, "
                      f"got {raw.get('action_mode')!r}")
    obs = raw.get("observation")
    if not (isinstance(obs, dict) and set(obs) == set(OBSERVATION_KEYS)):
        raise _refuse(path, f"observation must hold exactly {list(OBSERVATION_KEYS)}, "
                      f"got {obs!r}")
    try:  # EnvConfig checks each setting's type and range
        EnvConfig(**obs)
    except (TypeError, ValueError) as err:
        raise _refuse(path, f"observation settings: {err}") from None
    training = raw.get("training", {})
    if not isinstance(training, dict):
        raise _refuse(path, f"training must be a JSON object, got {training!r}")
    return PolicyMetadata(raw["algorithm"], tuple(arch), raw["activation"], raw["action_mode"],
                          dict(obs), training)


def _read_entries(path: Path) -> tuple[dict, bytes]:
    if not path.is_file():
        raise ValueError(f"policy model file {str(path)!r} does not exist")
    if path.stat().st_size > MAX_FILE_BYTES:
        raise _refuse(path, f"larger than {MAX_FILE_BYTES} bytes")
    try:
        with zipfile.ZipFile(path) as archive:
            entries = {info.filename: info for info in archive.infolist()}
            for name in (METADATA_ENTRY, WEIGHTS_ENTRY):
                if name not in entries:
                    raise _refuse(path, f"no {name} entry (not a ga-drive model file; files "
                                  "saved by SB3 alone are not loaded, since SB3's loader "
                                  "unpickles them)")
                if entries[name].file_size > MAX_FILE_BYTES:
                    raise _refuse(path, f"entry {name} is larger than {MAX_FILE_BYTES} bytes")
            meta_text = archive.read(METADATA_ENTRY)
            weights = archive.read(WEIGHTS_ENTRY)
    except zipfile.BadZipFile as err:
        raise _refuse(path, f"not a zip file ({err})") from None
    try:
        raw = json.loads(meta_text.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise _refuse(path, f"{METADATA_ENTRY} is not valid UTF-8 JSON ({err})") from None
    return raw, weights


def read_metadata(path: str | Path) -> PolicyMetadata:
    """The validated metadata of a model file, without loading its weights."""
    path = Path(path)
    raw, _ = _read_entries(path)
    return parse_metadata(raw, path)


def _policy_class(algorithm: str):
    if algorithm == "ppo":
        from stable_baselines3.common.policies import ActorCriticPolicy

        return ActorCriticPolicy
    from stable_baselines3.sac.policies import SACPolicy

    return SACPolicy


def load_policy(path: str | Path):
    """``(SB3 policy module in eval mode, PolicyMetadata)`` of a model file, nothing unpickled.

    Raises:
        ValueError: naming the file, when it is missing, not a ga-drive model file, or its
            metadata or tensors do not describe a policy we can rebuild.
        ImportError: with the install command, without the ``rl`` extra.
    """
    # MKL's reproducible mode: the MLP's sums in one order on every x86-64 CPU (by default MKL
    # picks its kernels by CPU and the actions differ in the last bits). MKL reads it at its
    # first call, so it holds unless this process used MKL before (docs/reproducibility.md).
    os.environ.setdefault("MKL_CBWR", "COMPATIBLE")
    try:
        import torch
    except ImportError as err:
        raise ImportError(requirement("rl", "an RL policy", ["torch"])) from err
    path = Path(path)
    raw, weights = _read_entries(path)
    meta = parse_metadata(raw, path)
    try:
        state = torch.load(io.BytesIO(weights), map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises UnpicklingError, RuntimeError, ... on bad data
        raise _refuse(path, f"{WEIGHTS_ENTRY} is not a plain tensor state dict ({err})") \
            from None
    from gymnasium import spaces

    obs_space = observation_space(meta.observation["n_preview"],
                                  meta.observation["n_obstacles_observed"])
    act_space = spaces.Box(-1.0, 1.0, (2,), dtype=obs_space.dtype)
    activation = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}[meta.activation]
    policy = _policy_class(meta.algorithm)(obs_space, act_space, lambda _: 0.0,
                                           net_arch=list(meta.net_arch),
                                           activation_fn=activation)
    try:
        policy.load_state_dict(state, strict=True)
    except (RuntimeError, TypeError, AttributeError) as err:
        raise _refuse(path, f"its tensors do not fit a {meta.algorithm} policy with net_arch "
                      f"{list(meta.net_arch)} ({str(err)[:300]})") from None
    for name, tensor in state.items():
        if not bool(torch.isfinite(tensor).all()):
            raise _refuse(path, f"tensor {name} holds non-finite values")
    policy.set_training_mode(False)
    return policy, meta


def save_policy(model, path: str | Path, config: EnvConfig, training: dict) -> Path:
    """Save an SB3 ``model`` trained on envs with ``config``'s settings, metadata inside."""
    path = Path(path)
    model.save(path)
    activation = type(model.policy.activation_fn()).__name__.lower()
    if activation not in ACTIVATIONS:
        raise ValueError(f"cannot record activation {activation!r}; use one of {ACTIVATIONS}")
    arch = model.policy.net_arch
    arch = arch["pi"] if isinstance(arch, dict) else arch
    meta = PolicyMetadata(
        algorithm=type(model).__name__.lower(), net_arch=tuple(int(n) for n in arch),
        activation=activation, action_mode=config.action_mode,
        observation={k: getattr(config, k) for k in OBSERVATION_KEYS},
        training=_jsonable(training))
    with zipfile.ZipFile(path, mode="a") as archive:
        archive.writestr(METADATA_ENTRY, json.dumps(meta.as_json(), indent=2))
    return path


def _jsonable(value):
    """``value`` with tuples as lists and non-finite floats as strings (strict JSON)."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value
