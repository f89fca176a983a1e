"""A trained stable-baselines3 policy behind the Policy protocol.

SB3 and torch are the optional ``rl`` extra and are imported lazily, so the rest of the
package never needs them. The model file is loaded without unpickling
(:mod:`planners.rl.model_file`); ``Sb3Policy`` calls the policy's
``predict(obs, deterministic=True)`` and ignores ``info`` but for converting its action to
the env's action mode: the RL policy only sees the normalised observation.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np

from ga_drive_env.action import MODE_ABSOLUTE, action_for_rates, input_rates, rate_scale
from ga_drive_env.info import StepInfo
from ga_drive_env.state import IX_DELTA, IX_TAU
from planners.context import PolicyContext
from planners.guard import ActionGuard
from planners.rl.model_file import PolicyMetadata, load_policy

SHIPPED_MODEL = "rl/data/ppo_urban_lap/model.zip"
"""The trained PPO policy that ships with the package (relative to ``planners``)."""


def shipped_model_path() -> Path:
    """Path of the shipped PPO model (see ``planners/rl/data/ppo_urban_lap/README.md``)."""
    return Path(str(resources.files("planners").joinpath(SHIPPED_MODEL)))


class Sb3Policy:
    """A loaded SB3 model behind the :class:`planners.base.Policy` protocol.

    A model trained with ``action_mode="absolute"`` (the training default: [delta, tau]
    targets explore far better than rates) drives an env in any mode: its targets are turned
    into the rates that the env's absolute mode would apply, then into the env's action.
    """

    def __init__(self, policy, metadata: PolicyMetadata, context: PolicyContext) -> None:
        self.policy = policy
        self.metadata = metadata
        self.context = context
        self.trained_mode = metadata.action_mode
        self.guard = ActionGuard(context)

    @classmethod
    def load(cls, path: str | Path, context: PolicyContext, algorithm: str | None = None
             ) -> Sb3Policy:
        """Load a model file written by :func:`planners.rl.model_file.save_policy`.

        Raises:
            ValueError: naming the file when it is missing or refused (see
                :func:`~planners.rl.model_file.load_policy`), or when ``algorithm`` is given
                and the file holds another algorithm's policy.
        """
        policy, meta = load_policy(path)
        if algorithm is not None and meta.algorithm != algorithm:
            raise ValueError(f"model file {str(path)!r} holds a {meta.algorithm} policy, not "
                             f"{algorithm}: use {meta.algorithm}:{path}")
        return cls(policy, meta, context)

    def reset(self, *, seed: int | None = None) -> None:
        """Deterministic actions need no state; ``seed`` is unused (the guard's counters reset)."""
        self.guard.reset()

    def act(self, obs: np.ndarray, info: StepInfo) -> np.ndarray:
        """The model's deterministic action in the env's mode, through :attr:`guard`."""
        expected = self.metadata.observation_size()
        if np.shape(obs) != (expected,):
            raise ValueError(f"this policy was trained on observations of length {expected} "
                             f"({self.metadata.observation}), got shape {np.shape(obs)}: make "
                             "the env with the same observation settings")
        action, _ = self.policy.predict(np.asarray(obs, dtype=np.float32), deterministic=True)
        ctx, x = self.context, info["state"]
        if self.trained_mode != ctx.action_mode:
            action = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
            veh = ctx.vehicle
            if self.trained_mode == "absolute":
                u = np.empty(2)
                input_rates(action[0], action[1], MODE_ABSOLUTE, x[IX_DELTA], x[IX_TAU],
                            ctx.dt, veh.kernel(), u)
            else:
                u = action * rate_scale(veh)
            # float32 like SB3's own actions, as converted actions always were (same results)
            action = action_for_rates(u, x, ctx.action_mode, ctx.dt, veh).astype(np.float32)
        return self.guard(action, x)
