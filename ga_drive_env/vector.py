"""UrbanLapVectorEnv: N urban-lap cars stepped in one compiled call.

``gym.make_vec("GaDrive/UrbanLap-v0", num_envs=N, vectorization_mode="vector_entry_point")``
builds it. Every car is a sub-env with an :class:`~ga_drive_env.env.UrbanLapEnv` of its own
for configuration and resets; a step runs :func:`ga_drive_env.kernels.episode.batch_step`,
the same kernel the single env calls, over all cars in parallel threads. A sub-env therefore
gives bit for bit the observations, rewards and infos of a single env built with the same
options, seed and actions.

Sub-envs may differ: ``per_env`` is a sequence of N option dicts merged over the shared
keyword options (e.g. ``[{"scenario": "lap"}, {"scenario": "parked", "mu": 0.4}, ...]``);
scenario, v_ref, mu (a number or a friction profile), obstacles, randomisation and time
limit may differ, while the track, the
action mode, the laps and the observation settings must be the same for all.

Autoreset follows Gymnasium 1.x (``autoreset_mode``, also in ``metadata``):

* ``NEXT_STEP`` (default): the step that ends a sub-env's episode returns its last
  observation, reward and ``terminated``/``truncated``; the next ``step`` ignores that
  sub-env's action and returns the first observation of a new episode, reward 0, both flags
  False and the reset info.
* ``SAME_STEP``: the ending step resets the sub-env at once; it returns the new episode's
  first observation, with the last one in ``info["final_obs"]`` and the last info in
  ``info["final_info"]`` (the SB3 adapter, ``planners.rl.vec_env``, uses this mode).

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
from ga_drive_env.info import StepInfo
from ga_drive_env.kernels.episode import END_NAMES, LAP_COMPLETE, batch_step
from ga_drive_env.kernels.obstacles import NO
from ga_drive_env.kernels.reward import NR, REWARD_TERM_NAMES
from ga_drive_env.state import IX_S, NU, NX

SHARED_OPTIONS = ("track", "action_mode", "laps", "n_preview", "preview_spacing",
                  "n_obstacles_observed", "obstacle_range", "reward", "reward_weights")
"""Options every sub-env must share (they fix the spaces, the track and the reward)."""
MAX_ENVS = 65_536
"""Most sub-envs of one batch [-]."""
END_REASONS = np.array(END_NAMES, dtype=object)
"""``END_NAMES`` as an array, indexed by the kernel's end codes."""
INFO_KEYS = ("state", "obstacles", "v_ref", "time", "progress", "min_clearance",
             "clearances", "input", "stage_cost", "termination", "reward_terms")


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
        options.pop("max_episode_steps", None)  # gym.make_vec passes the spec's (None)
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
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode}
        self.num_envs = int(num_envs)
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = None
        self.track = first.track
        self.dt = first.dt

        n, k_max = self.num_envs, max(e._obstacles_t0.shape[0] for e in self.envs)
        self._n_obstacles = np.array([e._obstacles_t0.shape[0] for e in self.envs], np.int64)
        self._states = np.zeros((n, NX))
        self._inputs = np.zeros((n, NU))
        self._works = np.zeros((n, 6, NX))
        self._obstacles_t0 = np.full((n, k_max, NO), np.nan)
        self._obstacles = np.full((n, k_max, NO), np.nan)
        self._gaps = np.full((n, k_max), np.nan)
        self._times = np.zeros(n)
        self._v_refs = np.zeros(n)
        self._start_s = np.zeros(n)
        self._time_limits = np.zeros(n)
        self._mus = np.array([e.mu for e in self.envs])
        b_max = max(e._mu_s.shape[0] for e in self.envs)
        self._n_breaks = np.array([e._mu_s.shape[0] for e in self.envs], np.int64)
        self._mu_s = np.zeros((n, b_max))
        self._mu_values = np.zeros((n, b_max))
        for i, e in enumerate(self.envs):
            self._mu_s[i, :self._n_breaks[i]] = e._mu_s
            self._mu_values[i, :self._n_breaks[i]] = e._mu_values
        self._obs = np.zeros((n, *self.single_observation_space.shape), np.float32)
        self._terms = np.zeros((n, NR))
        self._step_costs = np.zeros(n)
        self._ends = np.zeros(n, np.int64)
        self._rewards = np.zeros(n)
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
        return self._obs.copy(), self._infos(np.ones(self.num_envs, bool))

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
        e = self.envs[0]
        batch_step(self._actions, active, self._states, self._inputs, self._works,
                   self._obstacles_t0, self._n_obstacles, self._times, self._obstacles,
                   self._gaps, self._v_refs, self._start_s, self._time_limits, self._mus,
                   self._mu_s, self._mu_values, self._n_breaks,
                   e._table, e._xy, e.nominal_vehicle.kernel(), e._cost, e._reward,
                   e._step_params, self._obs, self._terms, self._step_costs, self._ends,
                   self._rewards)
        rewards = np.where(active, self._rewards, 0.0)
        terminated = active & (self._ends > 0) & (self._ends < LAP_COMPLETE)
        truncated = active & (self._ends >= LAP_COMPLETE)
        self._terminations[active] = END_REASONS[self._ends[active]]
        done = terminated | truncated
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            self._autoreset = done
            return (self._obs.copy(), rewards, terminated, truncated,
                    self._infos(np.ones(self.num_envs, bool)))
        infos = self._infos(active)
        if done.any():
            infos["final_obs"] = np.array([self._obs[i].copy() if done[i] else None
                                           for i in range(self.num_envs)], dtype=object)
            infos["_final_obs"] = done.copy()
            infos["final_info"] = self.sub_infos(infos, np.flatnonzero(done))
            infos["_final_info"] = done.copy()
            for i in np.flatnonzero(done):
                self._reset_env(i, None)
            reset_infos = self._infos(done)
            for key in INFO_KEYS:
                if key == "reward_terms":
                    for name in REWARD_TERM_NAMES:
                        infos[key][name][done] = reset_infos[key][name][done]
                else:
                    infos[key][done] = reset_infos[key][done]
        return self._obs.copy(), rewards, terminated, truncated, infos

    # ------------------------------------------------------------------ pieces
    def _reset_env(self, i: int, seed: int | None) -> None:
        env = self.envs[i]
        obs, _ = env.reset(seed=seed)
        k = self._n_obstacles[i]
        self._states[i] = env._state
        self._inputs[i] = 0.0
        self._obstacles_t0[i, :k] = env._start_obstacles
        self._obstacles[i, :k] = env._obstacles
        self._gaps[i, :k] = env._gaps
        self._times[i] = 0.0
        self._v_refs[i] = env.v_ref
        self._start_s[i] = env._start_s
        self._time_limits[i] = env.time_limit
        self._obs[i] = obs
        self._terms[i] = 0.0
        self._step_costs[i] = 0.0
        self._terminations[i] = None

    def _infos(self, mask: np.ndarray) -> dict:
        """The batched info of the current arrays; ``mask`` marks the sub-envs it describes."""
        k = self._n_obstacles
        gaps = self._gaps
        # padding is NaN: as inf it leaves each car's minimum over its own obstacles
        min_gap = np.where(np.isnan(gaps), np.inf, gaps).min(axis=1, initial=np.inf)
        info = {
            "state": self._states.copy(), "obstacles": self._obstacles.copy(),
            "v_ref": self._v_refs.copy(), "time": self._times.copy(),
            "progress": self._states[:, IX_S] - self._start_s, "min_clearance": min_gap,
            "clearances": gaps.copy(), "input": self._inputs.copy(),
            "stage_cost": self._step_costs.copy(),
            "termination": self._terminations.copy(),
            "reward_terms": {name: self._terms[:, j].copy()
                             for j, name in enumerate(REWARD_TERM_NAMES)},
            "n_obstacles": k.copy(),
        }
        for key in list(info):
            info["_" + key] = mask.copy()
        return info

    def sub_infos(self, infos: dict, indices: Sequence[int]) -> list[StepInfo]:
        """The single-env ``StepInfo`` of each sub-env in ``indices`` from a batched info."""
        out = []
        for i in indices:
            k = int(infos["n_obstacles"][i])
            out.append(StepInfo(
                state=infos["state"][i].copy(), obstacles=infos["obstacles"][i, :k].copy(),
                v_ref=float(infos["v_ref"][i]), time=float(infos["time"][i]),
                progress=float(infos["progress"][i]),
                min_clearance=float(infos["min_clearance"][i]),
                clearances=infos["clearances"][i, :k].copy(), input=infos["input"][i].copy(),
                stage_cost=float(infos["stage_cost"][i]),
                termination=infos["termination"][i],
                reward_terms={n: float(v[i]) for n, v in infos["reward_terms"].items()}))
        return out

    def close_extras(self, **kwargs: Any) -> None:
        """Close the sub-envs."""
        for env in self.envs:
            env.close()
