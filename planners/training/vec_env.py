"""The batched urban-lap env as a stable-baselines3 ``VecEnv`` (no Dummy/SubprocVecEnv).

SB3 wants the episode's last observation in ``infos[i]["terminal_observation"]`` and the
next episode's first observation returned in its place, i.e. Gymnasium's ``SAME_STEP``
autoreset; the batched env runs in that mode here. ``infos[i]["TimeLimit.truncated"]`` is
set on truncation (lap complete or time limit) without termination, so SB3 bootstraps the
value there instead of treating the end as a failure. An ended car's info also holds
``is_success`` (the lap was completed; SB3's evaluation counts it) and ``env_steps``, the
env steps of all cars so far (the monitor records it, so that learning curves are drawn
against steps). Imported only with the ``rl`` extra.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from ga_drive_env.vector import UrbanLapVectorEnv


class Sb3BatchedEnv(VecEnv):
    """N sub-envs of :class:`~ga_drive_env.vector.UrbanLapVectorEnv` behind SB3's ``VecEnv``.

    Args:
        num_envs: number of cars.
        per_env: per-car option overrides (see :mod:`ga_drive_env.vector`).
        **options: options shared by every car (``EnvConfig`` fields).
    """

    def __init__(self, num_envs: int, per_env: Sequence[Mapping[str, Any]] | None = None,
                 **options: Any) -> None:
        self.venv = UrbanLapVectorEnv(num_envs, per_env=per_env,
                                      autoreset_mode=AutoresetMode.SAME_STEP, **options)
        super().__init__(num_envs, self.venv.single_observation_space,
                         self.venv.single_action_space)
        self._actions = np.zeros((num_envs, 2), dtype=np.float32)
        self.env_steps = 0
        """Env steps of all cars so far [-]; a resumed run sets it to the checkpoint's."""

    def reset(self) -> np.ndarray:
        """Reset every car with the seeds given to :meth:`seed` (then forget them)."""
        seeds = self._seeds if any(s is not None for s in self._seeds) else None
        obs, _ = self.venv.reset(seed=seeds)
        self._reset_seeds()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Store the actions of the next :meth:`step_wait`."""
        self._actions = np.asarray(actions, dtype=np.float32).reshape(self.num_envs, 2)

    def step_wait(self):
        """One batched step; ended cars restart at once (``terminal_observation`` in info)."""
        obs, rewards, terminated, truncated, info = self.venv.step(self._actions)
        self.env_steps += self.num_envs
        dones = terminated | truncated
        infos: list[dict] = [{} for _ in range(self.num_envs)]
        for j, i in enumerate(np.flatnonzero(dones)):  # final_info lists the ended cars
            termination = info["final_info"][j]["termination"]
            infos[i] = {"terminal_observation": info["final_obs"][i],
                        "TimeLimit.truncated": bool(truncated[i] and not terminated[i]),
                        "termination": termination, "is_success": termination == "lap_complete",
                        "env_steps": self.env_steps}
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        """Close the cars."""
        self.venv.close()

    def get_attr(self, attr_name: str, indices=None) -> list:
        """``attr_name`` of each selected car's env."""
        return [getattr(self.venv.envs[i], attr_name) for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        """Set ``attr_name`` on each selected car's env."""
        for i in self._get_indices(indices):
            setattr(self.venv.envs[i], attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
        """Call ``method_name`` on each selected car's env."""
        return [getattr(self.venv.envs[i], method_name)(*method_args, **method_kwargs)
                for i in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        """No car is wrapped."""
        return [False for _ in self._get_indices(indices)]
