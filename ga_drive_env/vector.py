"""UrbanLapVectorEnv: N urban-lap cars stepped in one compiled call.

``gym.make_vec("GaDrive/UrbanLap-v0", num_envs=N, vectorization_mode="vector_entry_point")``
builds it. Every car is a sub-env with an :class:`~ga_drive_env.env.UrbanLapEnv` of its own
for configuration and resets; a step runs :func:`ga_drive_env.kernels.episode.batch_step`,
the same kernel the single env calls, over all cars in parallel threads. A sub-env therefore
gives bit for bit the observations, rewards and infos of a single env built with the same
options, seed and actions.

Sub-envs may differ: ``per_env`` is a sequence of N option dicts merged over the shared
keyword options (e.g. ``[{"scenario": "lap"}, {"scenario": "parked", "mu": 0.4}, ...]``);
scenario, v_ref, mu (a number or a friction profile), obstacles, randomisation, traffic
settings and time limit may differ, while the track, the action mode, the laps (or distance)
and the observation settings must be the same for all.

Autoreset follows Gymnasium 1.x (``autoreset_mode``, also in ``metadata``):

* ``NEXT_STEP`` (default): the step that ends a sub-env's episode returns its last
  observation, reward and ``terminated``/``truncated``; the next ``step`` ignores that
  sub-env's action and returns the first observation of a new episode, reward 0, both flags
  False and the reset info.
* ``SAME_STEP``: the ending step resets the sub-env at once; it returns the new episode's
  first observation, with the last one in ``info["final_obs"]`` and the last info in
  ``info["final_info"]`` (the SB3 adapter, ``planners.training.vec_env``, uses this mode).

A new episode of a sub-env is seeded like the single env: ``reset(seed=s)`` seeds sub-env i
with ``s + i``; autoresets continue each sub-env's own random stream.

``info`` is a dict of arrays with a leading batch axis and Gymnasium's ``_key`` masks: the
keys of :class:`~ga_drive_env.info.StepInfo`, with ``obstacles`` (N, K_max, 7) and
``clearances`` (N, K_max) padded with NaN beyond each sub-env's own obstacle count
(``n_obstacles``), ``termination`` an object array of reasons or None, and ``reward_terms`` a
dict of arrays.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ga_drive_env.env import UrbanLapEnv
from ga_drive_env.info import StepInfo, info_of, info_row
from ga_drive_env.kernels.episode import (
    END_NAMES,
    LAP_COMPLETE,
    batch_step,
    car_rows,
    make_cars,
    make_world,
)

SHARED_OPTIONS = ("track", "action_mode", "laps", "distance", "n_preview", "preview_spacing",
                  "n_obstacles_observed", "obstacle_range", "reward", "reward_weights")
"""Options every sub-env must share (they fix the spaces, the track and the reward)."""
MAX_ENVS = 65_536
"""Most sub-envs of one batch [-]."""
END_REASONS = np.array(END_NAMES, dtype=object)
"""``END_NAMES`` as an array, indexed by the kernel's end codes."""


class UrbanLapVectorEnv(VectorEnv):
    """N cars of ``GaDrive/UrbanLap-v0`` in one compiled step (see the module docstring)."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, *, per_env: Sequence[Mapping[str, Any]] | None = None,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
                 **options: Any) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) \
                or not 1 <= num_envs <= MAX_ENVS:
            raise ValueError(f"num_envs must be an integer in [1, {MAX_ENVS}], got {num_envs!r}")
        if per_env is not None and len(per_env) != num_envs:
            raise ValueError(f"per_env must hold num_envs = {num_envs} option dicts, "
                             f"got {len(per_env)}")
        try:
            self.autoreset_mode = AutoresetMode(autoreset_mode)
        except ValueError as err:
            raise ValueError(f"autoreset_mode must be one of "
                             f"{[m.value for m in AutoresetMode]}, got {autoreset_mode!r}") from err
        if self.autoreset_mode == AutoresetMode.DISABLED:
            raise ValueError("autoreset_mode DISABLED is not supported: use NEXT_STEP or "
                             "SAME_STEP")
        # gym.make_vec passes a spec's step limit; each car ends its episodes itself (time_limit)
        max_episode_steps = options.pop("max_episode_steps", None)
        first = UrbanLapEnv(**{**options, **(per_env[0] if per_env else {})})
        self.envs: list[UrbanLapEnv] = [first]
        for i in range(1, num_envs):
            own = {**options, **(per_env[i] if per_env else {})}
            own["track"] = first.track  # the same fitted track, not one fit per car
            self.envs.append(UrbanLapEnv(**own))
        for i, env in enumerate(self.envs):
            for name in SHARED_OPTIONS:
                if name != "track" and getattr(env.config, name) != getattr(first.config, name):
                    raise ValueError(f"per_env[{i}] sets {name} = "
                                     f"{getattr(env.config, name)!r}, but every sub-env must "
                                     f"share it ({getattr(first.config, name)!r} in sub-env 0)")
        if per_env and any("track" in o for o in per_env[1:]):
            raise ValueError("per_env may not set track: every sub-env drives the same track")
        longest = max(env.max_episode_steps for env in self.envs)
        if max_episode_steps is not None and max_episode_steps != longest:
            raise ValueError(f"max_episode_steps must be None or {longest}, the sub-envs' own "
                             "longest episode in steps: each ends its episodes at its time "
                             f"limit, so set time_limit [s] instead; got {max_episode_steps!r}")
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode}
        self.num_envs = int(num_envs)
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = None
        self.track = first.track
        self.dt = first.dt

        n = self.num_envs
        self.world = make_world(n, max(e.world.obstacles.shape[1] for e in self.envs),
                                max(e.world.mu_s.shape[1] for e in self.envs))
        """Every car's obstacles and friction (:class:`~ga_drive_env.kernels.episode.World`)."""
        self.cars = make_cars(n, self.single_observation_space.shape[0])
        """Every car's arrays (:class:`~ga_drive_env.kernels.episode.Cars`)."""
        self.params = first.params
        """The shared kernel parameters (every sub-env's are equal: SHARED_OPTIONS)."""
        for i, env in enumerate(self.envs):
            env.attach(*car_rows(self.world, self.cars, i))
        self._autoreset = np.zeros(n, dtype=bool)
        self._terminations = np.full(n, None, dtype=object)
        self._actions = np.zeros((n, 2))

    # ------------------------------------------------------------------ episode
    def reset(self, *, seed: int | Sequence[int | None] | None = None,
              options: dict | None = None) -> tuple[np.ndarray, dict]:
        """Reset every sub-env; an int seed seeds sub-env i with ``seed + i``."""
        if options:
            raise ValueError(f"reset options are not supported, got {sorted(options)}")
        if seed is None or isinstance(seed, (int, np.integer)):
            seeds = [None if seed is None else int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed must be an int or {self.num_envs} seeds, got {seed!r}")
        for i, s in enumerate(seeds):
            self._reset_env(i, s)
        self._autoreset[:] = False
        return self.cars.observations.copy(), self._infos(np.ones(self.num_envs, bool))

    def step(self, actions: np.ndarray):
        """Step every sub-env one control period (see the module docstring on autoreset)."""
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (self.num_envs, 2):
            raise ValueError(f"actions must have shape ({self.num_envs}, 2), got {a.shape}")
        if not np.all(np.isfinite(a)):
            bad = np.flatnonzero(~np.all(np.isfinite(a), axis=1))
            raise ValueError(f"actions must be finite; sub-envs {bad.tolist()} are not")
        self._actions[:] = a
        resetting = self._autoreset.copy()
        for i in np.flatnonzero(resetting):
            self._reset_env(i, None)
        active = ~resetting
        batch_step(self._actions, active, self.world, self.cars, self.params)
        ends = self.cars.ends
        rewards = np.where(active, self.cars.rewards, 0.0)
        terminated = active & (ends > 0) & (ends < LAP_COMPLETE)
        truncated = active & (ends >= LAP_COMPLETE)
        self._terminations[active] = END_REASONS[ends[active]]
        done = terminated | truncated
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            self._autoreset = done
            return (self.cars.observations.copy(), rewards, terminated, truncated,
                    self._infos(np.ones(self.num_envs, bool)))
        final = {}
        if done.any():
            ended = np.flatnonzero(done)
            final["final_obs"] = np.array([self.cars.observations[i].copy() if done[i] else None
                                           for i in range(self.num_envs)], dtype=object)
            final["_final_obs"] = done.copy()
            final["final_info"] = [info_of(self.world, self.cars, i, self._terminations[i])
                                   for i in ended]
            final["_final_info"] = done.copy()
            for i in ended:
                self._reset_env(i, None)
        # the ended cars' rows now hold their new episode: its first observation and info
        return (self.cars.observations.copy(), rewards, terminated, truncated,
                {**self._infos(active), **final})

    # ------------------------------------------------------------------ pieces
    def _reset_env(self, i: int, seed: int | None) -> None:
        """Reset sub-env ``i``: it writes its rows of ``world`` and ``cars`` in place."""
        self.envs[i].reset(seed=seed)
        self._terminations[i] = None

    def _infos(self, mask: np.ndarray) -> dict:
        """The batched info of the current arrays; ``mask`` marks the sub-envs it describes."""
        info = {**info_of(self.world, self.cars, slice(None), self._terminations),
                "n_obstacles": self.world.n_obstacles.copy()}
        for key in list(info):
            info["_" + key] = mask.copy()
        return info

    def sub_infos(self, infos: dict, indices: Sequence[int]) -> list[StepInfo]:
        """The single-env ``StepInfo`` of each sub-env in ``indices`` from a batched info."""
        return [info_row(infos, i) for i in indices]

    def close_extras(self, **kwargs: Any) -> None:
        """Close the sub-envs."""
        for env in self.envs:
            env.close()
