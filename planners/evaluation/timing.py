"""Plan throughput of the sampling planners at default sizes (docs/design.md §12; a benchmark).

:func:`time_plans` times the ``plan`` of the GA-MPC policy (one kernel call: 50 x 10
candidates, 20 steps of 0.12 s, 40 model steps each) or of MPPI (500 samples), warm-started
as in closed loop, and splits the time between the rollouts (the problem's evaluation,
:meth:`planners.problem.PlanningProblem.evaluate`: model and cost) and the rest (population
bookkeeping, random draws, obstacle prediction, the returned plan's states). The GA's split
replays the 10 generations of one of its own plans through the evaluation alone.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numba
import numpy as np

from ga_drive_env.kernels.obstacles import NO
from ga_drive_env.state import IX_PSI, IX_S, IX_TAU, IX_VX, NU, NX
from ga_drive_env.tracks.track import Track
from planners.context import PolicyContext
from planners.ga_mpc import GaMpcPolicy
from planners.mppi import MppiPolicy

PLANNERS = ("ga-mpc", "mppi")


@dataclass(frozen=True)
class PlanTiming:
    """Measured plan throughput.

    Attributes:
        planner: ``"ga-mpc"`` or ``"mppi"``.
        n_threads: numba threads used.
        n_plans: plans timed.
        plans_per_s: throughput [1/s].
        ms_per_plan: mean time per plan [ms].
        rollout_ms: of which rollouts and cost [ms].
        bookkeeping_ms: of which everything else [ms].
        n_rollouts: trajectories per plan [-].
        v: speed of the timed state [m/s].
    """

    planner: str
    n_threads: int
    n_plans: int
    plans_per_s: float
    ms_per_plan: float
    rollout_ms: float
    bookkeeping_ms: float
    n_rollouts: int
    v: float

    def as_dict(self) -> dict:
        """The fields as a plain dict, for JSON."""
        return asdict(self)


def _best_of(fn, n_plans: int, repeats: int) -> float:
    """Smallest mean time of ``fn`` over ``repeats`` batches of ``n_plans`` calls [s]."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n_plans):
            fn()
        best = min(best, (time.perf_counter() - t0) / n_plans)
    return best


def time_plans(planner: str = "ga-mpc", *, n_plans: int = 200, n_threads: int | None = None,
               v: float = 8.0, track: Track | None = None, repeats: int = 3,
               seed: int = 0) -> PlanTiming:
    """Plans per second of one planner at default sizes, on a straight of the urban lap.

    Args:
        planner: ``"ga-mpc"`` or ``"mppi"``.
        n_plans: plans per timed batch.
        n_threads: numba threads (None: numba's default, all cores); restored afterwards.
        v: speed of the state planned from, on the centreline at s = 0 [m/s].
        track: the road (default the urban lap).
        repeats: batches; the fastest counts (least disturbed by other load).
        seed: seed of the planner's generator.

    Returns:
        The timing, with the rollout/bookkeeping split.
    """
    if planner not in PLANNERS:
        raise ValueError(f"planner must be one of {PLANNERS}, got {planner!r}")
    context = PolicyContext(track=Track.urban_lap() if track is None else track)
    x0 = np.zeros(NX)
    x0[IX_S] = 0.0
    x0[IX_PSI] = float(context.track.heading(0.0))
    x0[IX_VX] = v
    x0[IX_TAU] = 5.0
    obstacles = np.zeros((0, NO))
    previous_threads = numba.get_num_threads()
    if n_threads is not None:
        numba.set_num_threads(n_threads)
    try:
        total, rollout_s, n_rollouts = _time_plans(planner, context, x0, obstacles, n_plans,
                                                   repeats, seed)
        used = numba.get_num_threads()
    finally:
        numba.set_num_threads(previous_threads)
    return PlanTiming(planner=planner, n_threads=used, n_plans=n_plans,
                      plans_per_s=1.0 / total, ms_per_plan=1e3 * total,
                      rollout_ms=1e3 * rollout_s, bookkeeping_ms=1e3 * (total - rollout_s),
                      n_rollouts=n_rollouts, v=v)


def _time_plans(planner, context, x0, obstacles, n_plans, repeats, seed):
    """(plan time, rollout time [s], rollouts per plan) of one planner from ``x0``."""
    policy = (GaMpcPolicy if planner == "ga-mpc" else MppiPolicy)(context)
    policy.reset(seed=seed)
    problem = policy.problem
    v_ref = float(x0[IX_VX])

    def one_plan():
        policy.plan(x0, obstacles, v_ref)  # warm-started by the previous plan, as in closed loop

    one_plan()  # compile and warm up
    batches, n_rollouts = _evaluated_inputs(policy, x0, obstacles, v_ref, seed)
    predictions = problem.predictions(obstacles)
    costs = np.empty(batches[0][1].shape[0])

    def evaluations():
        for first, inputs in batches:
            problem.evaluate(x0, inputs, v_ref, predictions, costs, first=first)

    evaluations()
    total = _best_of(one_plan, n_plans, repeats)
    rollout_s = _best_of(evaluations, n_plans, repeats)
    return total, min(rollout_s, total), n_rollouts


def _evaluated_inputs(policy, x0, obstacles, v_ref, seed):
    """The evaluations of one plan as ``[(first, inputs (P, N, NU)), ...]``, and its rollouts.

    GA-MPC: the generations of one real plan, replayed (the elite's cost carries over after
    the first). MPPI: its iterations of normal samples of its noise's size.
    """
    cfg = policy.config
    if isinstance(policy, GaMpcPolicy):
        generations = np.empty((cfg.n_gen, cfg.n_pop, cfg.n_steps, NU))
        policy.plan(x0, obstacles, v_ref, recorded=generations)
        return ([(0 if gen == 0 else 1, generations[gen]) for gen in range(cfg.n_gen)],
                cfg.n_pop + (cfg.n_gen - 1) * (cfg.n_pop - 1))
    samples = np.random.default_rng(seed).normal(size=(cfg.n_samples, cfg.n_steps, NU))
    samples *= np.array(cfg.sigma)
    return [(0, samples)] * cfg.n_iter, cfg.n_samples * cfg.n_iter


def _burn() -> None:  # pragma: no cover - runs in the burner processes until terminated
    x = 0.0
    while True:
        x = (x * 1.000001 + 1.0) % 1e6


class BusyMachine:
    """Context manager: one process per core spinning on the CPU, for busy-machine figures.

    Args:
        n_processes: burner processes; default one per core.
    """

    def __init__(self, n_processes: int | None = None) -> None:
        import os

        self.n_processes = n_processes or os.cpu_count() or 1
        self._procs: list = []

    def __enter__(self) -> BusyMachine:
        import multiprocessing

        context = multiprocessing.get_context("spawn")
        self._procs = [context.Process(target=_burn, daemon=True)
                       for _ in range(self.n_processes)]
        for p in self._procs:
            p.start()
        time.sleep(0.5)  # let them reach their loop
        return self

    def __exit__(self, *exc) -> None:
        for p in self._procs:
            p.terminate()
        for p in self._procs:
            p.join(timeout=5)


@dataclass(frozen=True)
class RealTimeTiming:
    """Plan times of one closed-loop GA-MPC (or other) episode, in milliseconds."""

    policy: str
    n_threads: int
    threading_layer: str
    busy_processes: int
    termination: str
    mean_ms: float
    p50_ms: float
    p95_ms: float
    max_ms: float
    real_time_factor: float

    def as_dict(self) -> dict:
        """The fields as a plain dict, for JSON."""
        return asdict(self)


def time_closed_loop(policy: str = "ga-mpc", scenario: str = "lap", v_ref: float = 8.0,
                     n_threads: int | None = None, busy: int = 0,
                     seed: int = 0) -> RealTimeTiming:
    """Plan times of ``policy`` driving one whole episode, optionally on a busy machine.

    Args:
        policy: policy name.
        scenario: scenario name.
        v_ref: reference speed [m/s].
        n_threads: numba threads (default: all).
        busy: burner processes running meanwhile (0: none; see :class:`BusyMachine`).
        seed: episode seed.
    """
    import contextlib

    import gymnasium as gym

    import ga_drive_env
    from planners.evaluation.episode import run_episode
    from planners.registry import make_policy

    if n_threads is not None:
        numba.set_num_threads(n_threads)
    env = gym.make(ga_drive_env.ENV_ID, scenario=scenario, v_ref=v_ref)
    agent = make_policy(policy, PolicyContext.from_env(env))
    warm = gym.make(ga_drive_env.ENV_ID, scenario=scenario, v_ref=v_ref, time_limit=1.0)
    run_episode(warm, agent, seed=seed, record_plans=False)  # compile outside the timing
    with BusyMachine(busy) if busy else contextlib.nullcontext():
        result = run_episode(env, agent, seed=seed, record_plans=False)
    ms = result.plan_times * 1e3
    return RealTimeTiming(policy, numba.get_num_threads(), numba.threading_layer(), busy,
                          result.termination, float(ms.mean()), float(np.percentile(ms, 50)),
                          float(np.percentile(ms, 95)), float(ms.max()),
                          float(result.metrics["real_time_factor"]))
