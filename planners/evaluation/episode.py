"""The one loop every policy goes through, and the paper's experiments over policies.

``run_episode`` drives one env episode with one policy and records what the metrics and the
figures need. An :class:`EpisodeSpec` names one episode and the env it runs in (ours, or a
highway-env scene through :class:`~ga_drive_env.highway.env.HighwayBridgeEnv`); ``run_spec``
builds both from it. ``evaluate`` runs the episodes of a sweep (an :class:`EvalConfig`, or
:class:`~planners.evaluation.highway.HighwayEvalConfig`), serially, in a process pool or on
Ray (same results: every episode is seeded and built from scratch in its worker).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import gymnasium as gym
import numpy as np

from ga_drive_env import ENV_ID
from ga_drive_env.config import EnvConfig
from ga_drive_env.friction import FrictionPatch, FrictionProfile
from ga_drive_env.highway.bridge import ENV_PREFIX, BridgeConfig
from ga_drive_env.highway.env import HighwayBridgeEnv
from ga_drive_env.kernels.vehicle import with_friction
from ga_drive_env.scenarios import check_scenario_on_track, get_scenario
from ga_drive_env.state import IX_S
from ga_drive_env.suites import SuiteEpisode, get_suite
from ga_drive_env.tracks.track import load_track
from ga_drive_env.traffic import TrafficConfig
from planners.base import Policy, SupportsPlan
from planners.context import PolicyContext
from planners.errors import ConfigError
from planners.evaluation.jobs import JobResults
from planners.evaluation.metrics import episode_metrics
from planners.evaluation.pool import run_jobs
from planners.registry import check_buildable, make_policy, validate_policy_name

MAX_SEED = 2**32 - 1
"""Largest seed numpy's generators take."""


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode of an evaluation: which policy, where, how fast, how slippery, which seed."""

    policy: str
    scenario: str
    v_ref: float
    mu: float
    seed: int
    track: str = "urban_lap"
    time_limit: float | None = None
    friction_patches: tuple[FrictionPatch, ...] | None = None
    """Patches of other friction on a road of friction ``mu`` (None: the scenario's)."""
    bridge: BridgeConfig | None = None
    """The highway-env scene the episode runs in (a
    :class:`~ga_drive_env.highway.env.HighwayBridgeEnv`; ``scenario``, ``v_ref`` and
    ``time_limit`` then repeat its id, speed and duration); None: ``GaDrive/UrbanLap-v0``."""
    distance: float | None = None
    """Metres the episode drives (None: one lap)."""
    traffic: TrafficConfig | None = None
    """What a sampled scenario draws (None: its defaults)."""
    suite: str | None = None
    """The suite the episode belongs to (None: none)."""
    episode: int | None = None
    """The episode's index in ``suite``."""

    @classmethod
    def of_suite(cls, policy: str, episode: SuiteEpisode) -> EpisodeSpec:
        """Episode ``episode`` of a suite driven by ``policy``.

        A sampled scenario's v_ref is drawn at reset: NaN here, the row records the drawn one.
        """
        kw = episode.env_kwargs
        return cls(policy, kw["scenario"], float(kw.get("v_ref", math.nan)),
                   float(kw.get("mu", 0.7)), episode.seed, kw.get("track", "urban_lap"),
                   distance=kw.get("distance"), traffic=kw.get("traffic"), suite=episode.suite,
                   episode=episode.index)

    @property
    def sampled(self) -> bool:
        """Whether the env draws the scenario at reset (``scenario="random"``)."""
        return self.bridge is None and get_scenario(self.scenario).sampled

    def make_env(self, render_mode: str | None = None) -> gym.Env:
        """The episode's env, built afresh: the bridge's scene, else ours (:meth:`env_kwargs`)."""
        if self.bridge is not None:
            return HighwayBridgeEnv(self.bridge)
        return gym.make(ENV_ID, render_mode=render_mode, **self.env_kwargs())

    def env_kwargs(self) -> dict:
        """Keywords for ``gym.make``."""
        mu = self.mu if self.friction_patches is None else FrictionProfile(
            base=self.mu, patches=self.friction_patches)
        kw = {"scenario": self.scenario, "v_ref": None if self.sampled else self.v_ref,
              "mu": mu, "track": self.track, "time_limit": self.time_limit}
        for name in ("distance", "traffic"):
            if getattr(self, name) is not None:
                kw[name] = getattr(self, name)
        return kw

    def plant_friction(self) -> FrictionProfile:
        """The friction along the road that the episode's plant drives on."""
        return get_scenario(self.scenario).plant_friction(self.env_kwargs()["mu"])


@dataclass
class EpisodeResult:
    """What one episode recorded (SI units, layouts of :mod:`ga_drive_env.state`).

    Attributes:
        spec: the episode's configuration.
        t: (T + 1,) time [s].
        states: (T + 1, NX) plant states.
        inputs: (T, NU) applied input rates [rad/s, N m/s].
        obstacles: (T + 1, K, 7) obstacle measurements.
        clearances: (T + 1, K) accurate gaps [m].
        plan_times: (T,) compute time of each ``act`` [s].
        stage_costs: (T,) paper stage cost times dt per step [-].
        plans: predicted states (N + 1, NX) behind each action, or None per step.
        termination: why the episode ended.
        metrics: :func:`planners.evaluation.metrics.episode_metrics` plus the spec's fields.
        obstacle_names: names of the obstacles in column order.
        diagnostics: (T,) per name, what the policy's ``diagnostics()`` returned after each
            ``act`` (e.g. an adaptive planner's friction estimate; NaN where a step lacked
            the name); empty when the policy has no ``diagnostics``.
    """

    spec: EpisodeSpec
    t: np.ndarray
    states: np.ndarray
    inputs: np.ndarray
    obstacles: np.ndarray
    clearances: np.ndarray
    plan_times: np.ndarray
    stage_costs: np.ndarray
    plans: list
    termination: str
    metrics: dict
    obstacle_names: tuple[str, ...] = ()
    diagnostics: dict[str, np.ndarray] = field(default_factory=dict)


def run_episode(env: gym.Env, policy: Policy, seed: int, *, spec: EpisodeSpec | None = None,
                record_plans: bool = True, frames: list | None = None,
                frame_every: int = 2) -> EpisodeResult:
    """Drive one episode; the policy sees only (observation, info).

    Args:
        env: a ``GaDrive/UrbanLap-v0`` env or a
            :class:`~ga_drive_env.highway.env.HighwayBridgeEnv` (wrapped or not).
        policy: any :class:`planners.base.Policy`.
        seed: seeds both the env and the policy.
        spec: recorded in the result (filled from the env when None, :func:`default_spec`).
        record_plans: keep the planned horizon of every step (for figures).
        frames: when given, rendered rgb frames are appended every ``frame_every`` steps
            (the env must have ``render_mode="rgb_array"``).
        frame_every: frame decimation.
    """
    base = env.unwrapped
    obs, info = env.reset(seed=seed)
    policy.reset(seed=seed)
    shows_plan = isinstance(policy, SupportsPlan)
    draws_plan = hasattr(base, "show_plan")
    diagnose = callable(getattr(policy, "diagnostics", None))
    diagnostics: list[dict] = []
    states, obstacles, clearances = [info["state"]], [info["obstacles"]], [info["clearances"]]
    inputs, plan_times, stage_costs, plans = [], [], [], []
    while True:
        start = time.perf_counter()
        action = policy.act(obs, info)
        plan_times.append(time.perf_counter() - start)
        plan = policy.last_plan if shows_plan else None
        plans.append(plan.states if (plan is not None and record_plans) else None)
        if diagnose:
            diagnostics.append(dict(policy.diagnostics()))
        obs, _, terminated, truncated, info = env.step(action)
        states.append(info["state"])
        obstacles.append(info["obstacles"])
        clearances.append(info["clearances"])
        inputs.append(info["input"])
        stage_costs.append(info["stage_cost"])
        if frames is not None and len(inputs) % frame_every == 0:
            if draws_plan:
                base.show_plan(None if plan is None else plan.states)
            frames.append(env.render())
        if terminated or truncated:
            break
    states = np.asarray(states)
    inputs = np.asarray(inputs)
    clearances = np.asarray(clearances)
    spec = spec or default_spec(env, type(policy).__name__, seed)
    metrics = episode_metrics(
        states=states, inputs=inputs, clearances=clearances, plan_times=np.asarray(plan_times),
        stage_costs=np.asarray(stage_costs), termination=info["termination"],
        v_ref=base.v_ref, dt=base.dt, y_bounds=base.track.bounds(states[:, IX_S]),
        track=base.track.table(), **plant_model(base))
    metrics = {"policy": spec.policy, "scenario": spec.scenario, "track": spec.track,
               "v_ref": base.v_ref if spec.sampled else spec.v_ref, "mu": spec.mu,
               "seed": spec.seed, **metrics}
    if spec.suite is not None:
        metrics = {"suite": spec.suite, "episode": spec.episode, **metrics,
                   **layout_columns(base, np.asarray(clearances), states)}
    return EpisodeResult(
        spec=spec, t=np.arange(len(states)) * base.dt, states=states, inputs=inputs,
        obstacles=np.asarray(obstacles), clearances=clearances,
        plan_times=np.asarray(plan_times), stage_costs=np.asarray(stage_costs), plans=plans,
        termination=info["termination"], metrics=metrics, obstacle_names=obstacle_names(env),
        diagnostics={name: np.array([row.get(name, np.nan) for row in diagnostics])
                     for name in dict.fromkeys(k for row in diagnostics for k in row)})


def plant_model(base) -> dict:
    """The plant's vehicle kernel and friction breakpoints of an unwrapped env (metrics' keys).

    The urban env drives the nominal car on its own friction profile; the highway bridge's
    plant is its nominal car.
    """
    if isinstance(base, HighwayBridgeEnv):
        return {"vehicle_kernel": base.nominal_vehicle.kernel()}
    return {"vehicle_kernel": with_friction(base.nominal_vehicle.kernel(), base.friction.base),
            "friction_breaks": base.friction.breakpoints()}


def default_spec(env: gym.Env, policy: str, seed: int) -> EpisodeSpec:
    """The spec of an episode of ``env`` run without one (highway-env: its id, mu NaN)."""
    base = env.unwrapped
    if isinstance(base, HighwayBridgeEnv):
        return bridge_spec(policy, seed, base.config)
    return EpisodeSpec(policy=policy, scenario=base.scenario.name, v_ref=base.v_ref,
                       mu=base.mu, seed=seed)


def bridge_spec(policy: str, seed: int, bridge: BridgeConfig) -> EpisodeSpec:
    """The spec of an episode of the highway-env scene ``bridge`` (mu NaN: not ours)."""
    return EpisodeSpec(policy=policy, scenario=bridge.env_id, v_ref=bridge.v_ref, mu=math.nan,
                       seed=seed, track=f"{ENV_PREFIX}{bridge.env_id}",
                       time_limit=bridge.duration, bridge=bridge)


def obstacle_names(env: gym.Env) -> tuple[str, ...]:
    """Names of ``env``'s obstacles in the column order of ``info["obstacles"]``."""
    return env.unwrapped.obstacle_names


def layout_columns(base, clearances: np.ndarray, states: np.ndarray) -> dict:
    """What a suite row adds: the layout driven and where the episode ended.

    ``layout``: the counts of parked, slow and oncoming cars and friction patches;
    ``closest_obstacle``: the obstacle of the smallest clearance of the episode (empty
    without obstacles); ``end_in_turn``: whether the episode ended inside a turn of the road.
    """
    names = [o.name for o in base.obstacles]
    kinds = {kind: sum(n.startswith(kind) for n in names)
             for kind in ("parked", "slow", "oncoming")}
    layout = " ".join(f"{k}={v}" for k, v in kinds.items())
    layout += f" patches={len(base.friction.patches)}"
    closest = ""
    if names and np.isfinite(clearances).any():
        closest = names[int(np.nanargmin(np.nanmin(clearances, axis=0)))]
    s_end = float(states[-1, IX_S]) % base.track.length
    in_turn = any((s_end - t.s_start) % base.track.length
                  <= (t.s_end - t.s_start) % base.track.length for t in base.track.turns())
    return {"road": base.track.name, "layout": layout, "closest_obstacle": closest,
            "end_in_turn": in_turn}


def bridge_metrics(result: EpisodeResult, env: HighwayBridgeEnv) -> dict:
    """What an episode on a highway-env scene adds to its metrics.

    The ``HIGHWAY_COLUMNS`` of :mod:`planners.evaluation.highway`. ``survived``: the whole
    duration driven (the time limit reached; no lap ends a highway episode, so ``completed``
    keeps its meaning, a lap driven, and is False); ``off_road``: the CoG left the road;
    ``highway_off_road_steps``: steps where highway-env's own ``on_road`` is False;
    ``highway_step_ms``: mean highway-env step time [ms]; ``laps``: laps driven [-].
    """
    steps = len(result.inputs)
    return {"survived": result.termination == "time_limit",
            "off_road": result.termination == "off_road",
            "highway_off_road_steps": int(env.highway_off_road_steps),
            "highway_step_ms": env.step_seconds / steps * 1e3 if steps else math.nan,
            "laps": result.metrics["progress_m"] / env.track.length}


def run_spec(spec: EpisodeSpec, record_plans: bool = True) -> EpisodeResult:
    """Build env and policy for ``spec`` from scratch and run it (a pool or Ray task)."""
    env = spec.make_env()
    policy = make_policy(spec.policy, PolicyContext.from_env(env))
    try:
        result = run_episode(env, policy, spec.seed, spec=spec, record_plans=record_plans)
        if spec.bridge is not None:
            result.metrics.update(bridge_metrics(result, env.unwrapped))
        return result
    finally:
        env.close()


def check_policies(owner: str, policies: Sequence[str]) -> None:
    """ConfigError ``owner.policies`` unless each names a policy buildable here, options valid."""
    if not policies:
        raise ConfigError(owner, "policies", "must name at least one policy")
    for name in policies:
        try:
            validate_policy_name(name)
            check_buildable(name)
        except ValueError as err:
            raise ConfigError.of(owner, "policies", err) from None


def check_seeds(owner: str, seeds: Sequence[int]) -> None:
    """ConfigError ``owner.seeds`` unless there are seeds, each an integer in [0, MAX_SEED]."""
    if not seeds:
        raise ConfigError(owner, "seeds", "must not be empty")
    for seed in seeds:
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not (
                0 <= seed <= MAX_SEED):
            raise ConfigError(owner, "seeds", f"must be integers in [0, {MAX_SEED}], got {seed}")


def check_workers(owner: str, workers: int) -> None:
    """ConfigError ``owner.workers`` unless it is an integer >= 1."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError(owner, "workers", f"must be >= 1, got {workers}")


@dataclass(frozen=True)
class EvalConfig:
    """An evaluation: the cross product of policies, scenarios, speeds, frictions and seeds.

    ``v_refs`` / ``mus`` of None mean each scenario's paper values (docs/design.md §6).
    """

    policies: tuple[str, ...] = ("ga-mpc",)
    """Policy names (see :func:`planners.registry.policy_names`)."""
    scenarios: tuple[str, ...] = ("lap",)
    """Scenario names."""
    v_refs: tuple[float, ...] | None = (8.0,)
    """Reference speeds [m/s]; None: the paper's per scenario."""
    mus: tuple[float, ...] | None = None
    """Plant frictions [-]; None: the paper's per scenario."""
    seeds: tuple[int, ...] = (0,)
    """Seeds; each episode seeds env and policy with it."""
    track: str = "urban_lap"
    """Track name or CSV path."""
    time_limit: float | None = None
    """Episode time limit [s]; None: the env's default (twice the lap time + 30 s)."""
    friction_patches: tuple[FrictionPatch, ...] | None = None
    """Patches of other friction on each episode's road (None: the scenario's)."""
    workers: int = 1
    """Processes for the sweep (1: in this process)."""
    record_plans: bool = True
    """Keep each step's planned horizon (needed by the top-view figures)."""
    suite: str | None = None
    """A benchmark suite (:mod:`ga_drive_env.suites`) whose first ``n_episodes`` episodes
    each policy drives, instead of the cross product of scenarios, speeds, frictions and
    seeds (those fields then keep their defaults)."""
    n_episodes: int | None = None
    """Episodes of ``suite`` [-] (None: all of it)."""
    extra: dict = field(default_factory=dict, compare=False)
    """Free-form metadata written to config.json."""

    def __post_init__(self) -> None:
        """Check every field, and each value as the episode's env would, before any episode.

        Raises:
            ConfigError: naming the field (its ``field``; ``refused`` when the env, the
                registry, the track or the friction profile refused the value).
        """
        owner = "EvalConfig"
        check_policies(owner, self.policies)
        check_workers(owner, self.workers)
        if self.suite is not None or self.n_episodes is not None:
            self._check_suite(owner)
            return
        for name in self.scenarios:
            try:
                get_scenario(name)
            except ValueError as err:
                raise ConfigError.of(owner, "scenarios", err) from None
        check_seeds(owner, self.seeds)
        for name, values in (("v_refs", self.v_refs), ("mus", self.mus)):
            if values is not None and (not values or min(values) < 0 or
                                       not all(math.isfinite(v) for v in values)):
                raise ConfigError(owner, name, f"must be finite values >= 0, got {values}")
        if self.time_limit is not None and not (math.isfinite(self.time_limit)
                                                and self.time_limit > 0):
            raise ConfigError(owner, "time_limit", f"must be > 0 s, got {self.time_limit:g}")
        try:
            track = load_track(self.track)
        except ValueError as err:
            raise ConfigError.of(owner, "track", err) from None
        for name in self.scenarios:
            try:
                check_scenario_on_track(get_scenario(name), track,
                                        own_friction=self.friction_patches is not None)
            except ValueError as err:
                raise ConfigError.of(owner, "scenarios", err) from None
        self._check_env_values(owner, track.length)

    def _check_suite(self, owner: str) -> None:
        """The suite exists and holds ``n_episodes``; the grid's fields keep their defaults."""
        if self.suite is None:
            raise ConfigError(owner, "n_episodes", f"needs a suite, got {self.n_episodes!r}")
        try:
            get_suite(self.suite).episodes(self.n_episodes)
        except ValueError as err:
            raise ConfigError.of(owner, "suite" if "must be one of" in str(err)
                                 else "n_episodes", err) from None
        defaults = EvalConfig.__dataclass_fields__
        for name in ("scenarios", "v_refs", "mus", "seeds", "track", "time_limit",
                     "friction_patches"):
            if getattr(self, name) != defaults[name].default:
                raise ConfigError(owner, name, f"does not apply to a suite run (the suite "
                                  f"{self.suite!r} sets every episode), got "
                                  f"{getattr(self, name)!r}")

    def _check_env_values(self, owner: str, length: float) -> None:
        """Each episode's speed, friction and time limit as its env takes them, field by field."""
        episodes = self.episodes()
        checks = [("v_refs", [{"scenario": e.scenario, "v_ref": e.v_ref} for e in episodes]),
                  ("mus", [{"scenario": e.scenario, "mu": e.mu} for e in episodes]),
                  ("time_limit", [{"time_limit": self.time_limit}])]
        for name, keywords in checks:
            for kw in {tuple(sorted(k.items())): k for k in keywords}.values():
                try:
                    EnvConfig(**kw)
                except (TypeError, ValueError) as err:
                    raise ConfigError.of(owner, name, err) from None
        if self.friction_patches is not None:
            for mu in sorted({e.mu for e in episodes}):
                try:
                    FrictionProfile(base=mu, patches=self.friction_patches).check_on(length)
                except ValueError as err:
                    raise ConfigError.of(owner, "friction_patches", err) from None

    def records_plans(self, spec: EpisodeSpec) -> bool:
        """Whether the episode ``spec`` keeps its planned horizons: all do when asked."""
        return self.record_plans

    def episodes(self) -> list[EpisodeSpec]:
        """Every episode of the sweep, in a fixed order.

        A suite's go episode by episode, each driven by every policy in turn, so that an
        interrupted run holds pairs.
        """
        if self.suite is not None:
            return [EpisodeSpec.of_suite(policy, episode)
                    for episode in get_suite(self.suite).episodes(self.n_episodes)
                    for policy in self.policies]
        out = []
        for scenario in self.scenarios:
            spec = get_scenario(scenario)
            for policy in self.policies:
                for v_ref in self.v_refs or spec.v_refs:
                    for mu in self.mus or spec.mus:
                        out.extend(EpisodeSpec(policy, scenario, float(v_ref), float(mu), seed,
                                               self.track, self.time_limit,
                                               self.friction_patches)
                                   for seed in self.seeds)
        return out


def episode_label(spec: EpisodeSpec) -> str:
    """The configuration of one episode in a line (progress bar, failure reports)."""
    if spec.bridge is not None:
        return f"{spec.policy} seed {spec.seed}"
    if spec.suite is not None:
        return f"{spec.policy} {spec.suite} episode {spec.episode} ({spec.track}, {spec.scenario})"
    extra = "" if spec.track == "urban_lap" else f" track={spec.track}"
    if spec.time_limit is not None:
        extra += f" time_limit={spec.time_limit:g}"
    return (f"{spec.policy} {spec.scenario} v_ref={spec.v_ref:g} mu={spec.mu:g} "
            f"seed={spec.seed}{extra}")


class Sweep(Protocol):
    """What :func:`evaluate` runs: :class:`EvalConfig` or ``HighwayEvalConfig``."""

    workers: int
    """Pool processes (or Ray tasks at once)."""

    def episodes(self) -> list[EpisodeSpec]:
        """Every episode, in a fixed order."""

    def records_plans(self, spec: EpisodeSpec) -> bool:
        """Whether the episode ``spec`` keeps its planned horizons (for figures)."""


def evaluate(config: Sweep, progress: bool = True, *, backend: str = "pool",
             ray_address: str | None = None, threads: int | None = None,
             on_result: Callable[[int, EpisodeResult], None] | None = None) -> JobResults:
    """Run every episode of ``config``; a tqdm bar counts episodes.

    Args:
        config: the sweep.
        progress: show the bar.
        backend: ``"pool"`` (``config.workers`` processes) or ``"ray"`` (Ray tasks, at most
            ``config.workers`` at once), see :func:`planners.evaluation.pool.run_jobs`.
        ray_address: the Ray cluster (default ``RAY_ADDRESS``, else a local Ray).
        threads: numba threads per episode (default 1).
        on_result: called as ``on_result(episode index, result)`` as each episode finishes.

    Returns:
        The finished episodes in sweep order, with ``interrupted`` and ``failures``.
    """
    specs = config.episodes()
    return run_jobs(run_spec, [(s, config.records_plans(s)) for s in specs], config.workers,
                    [episode_label(s) for s in specs], progress, on_result, backend=backend,
                    ray_address=ray_address, threads=threads)


def record_frames(spec: EpisodeSpec, frame_every: int = 2) -> tuple[EpisodeResult, list]:
    """Run ``spec`` with rgb_array rendering; the result and every ``frame_every``-th frame."""
    env = spec.make_env(render_mode="rgb_array")
    policy = make_policy(spec.policy, PolicyContext.from_env(env))
    frames: list = []
    try:
        result = run_episode(env, policy, spec.seed, spec=spec, frames=frames,
                             frame_every=frame_every)
    finally:
        env.close()
    return result, frames


def evaluate_for_documents(config: Sweep, study: str, *, backend: str = "pool",
                           ray_address: str | None = None,
                           threads: int | None = None) -> JobResults | int:
    """Run a study's sweep whose rows become documents: all of it, or an exit code.

    The study (``study``, its name in messages) writes nothing unless every episode ran:
    2 when Ray could not run them, 130 when interrupted, 1 when episodes failed (each
    listed with its traceback on stderr).
    """
    try:
        results = evaluate(config, backend=backend, ray_address=ray_address, threads=threads)
    except (ConnectionError, ImportError, ValueError) as err:  # Ray: no cluster, no CPUs
        print(f"{study}: error: {err}", file=sys.stderr)
        return 2
    if results.interrupted:
        print(f"interrupted: {len(results)} of {len(config.episodes())} episodes finished; "
              "no documents written", file=sys.stderr)
        return 130
    if results.failures:
        print(f"{len(results.failures)} episodes failed, no documents written:",
              file=sys.stderr)
        for failure in results.failures:
            print(f"  {failure}\n{failure.traceback}", file=sys.stderr)
        return 1
    return results
