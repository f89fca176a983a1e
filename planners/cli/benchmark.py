"""Benchmarks (docs/design.md §12): env steps/s against highway-env, and planner plans/s.

The whole benchmark, installed as ``ga-drive-benchmark`` (``python -m planners.cli.benchmark``
from a checkout); :func:`time_steps` times any Gymnasium env the same way.

ga-drive-benchmark env        # UrbanLap-v0 and highway-env racetrack-v0, same run
ga-drive-benchmark vec        # the batched env at N = 1, 16, 64, 256 against the single env
ga-drive-benchmark planner    # GA-MPC and MPPI plans/s, both cores and one core
ga-drive-benchmark realtime   # GA-MPC plan times over a lap at 8 m/s, idle and busy machine

:func:`time_plans` times the ``plan`` of the GA-MPC policy (one kernel call: 50 x 10
candidates, 20 steps of 0.12 s, 40 model steps each) or of MPPI (500 samples), warm-started
as in closed loop, and splits the time between the rollouts (the problem's evaluation,
:meth:`planners.problem.PlanningProblem.evaluate`: model and cost) and the rest (population
bookkeeping, random draws, obstacle prediction, the returned plan's states). The GA's split
replays the 10 generations of one of its own plans through the evaluation alone.
"""

from __future__ import annotations

import contextlib
import json
import multiprocessing
import os
import platform
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

import gymnasium as gym
import numba
import numpy as np

import ga_drive_env
from ga_drive_env.kernels.obstacles import NO
from ga_drive_env.state import IX_PSI, IX_S, IX_TAU, IX_VX, NU, NX
from ga_drive_env.tracks.track import Track
from planners.cli.parser import CommandParser
from planners.context import PolicyContext
from planners.evaluation.episode import run_episode
from planners.ga_mpc import GaMpcPolicy
from planners.mppi import MppiPolicy
from planners.registry import make_policy

VEC_SIZES = (1, 16, 64, 256)
"""Batch sizes timed by ``ga-drive-benchmark vec``."""


def time_steps(make_env: Callable[[], gym.Env], n_steps: int = 20_000, seed: int = 0,
               warmup: int = 200) -> float:
    """Steps per second of ``make_env()`` under uniformly random actions, resets included.

    The first ``warmup`` steps (JIT compilation, caches) are not timed; the action samples
    are drawn before timing so only ``step``/``reset`` are measured.
    """
    env = make_env()
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(1000)]
    env.reset(seed=seed)
    for i in range(warmup):
        _, _, term, trunc, _ = env.step(actions[i % len(actions)])
        if term or trunc:
            env.reset()
    start = time.perf_counter()
    for i in range(n_steps):
        _, _, term, trunc, _ = env.step(actions[i % len(actions)])
        if term or trunc:
            env.reset()
    elapsed = time.perf_counter() - start
    env.close()
    return n_steps / elapsed


def time_vector_steps(make_vec: Callable[[], gym.vector.VectorEnv], n_steps: int = 200,
                      seed: int = 0, warmup: int = 20) -> float:
    """Car steps per second (batch steps times cars) of ``make_vec()`` under random actions.

    Autoresets happen inside the timed steps, as in training.
    """
    env = make_vec()
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(50)]
    env.reset(seed=seed)
    for i in range(warmup):
        env.step(actions[i % len(actions)])
    start = time.perf_counter()
    for i in range(n_steps):
        env.step(actions[i % len(actions)])
    elapsed = time.perf_counter() - start
    env.close()
    return n_steps * env.num_envs / elapsed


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
        self.n_processes = n_processes or os.cpu_count() or 1
        self._procs: list = []

    def __enter__(self) -> BusyMachine:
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


def bench_env(n_steps: int, highway_steps: int) -> dict:
    """Steps/s of UrbanLap-v0 (random actions, no render) and of racetrack-v0 if installed."""
    out = {"urban_lap_steps_per_s": time_steps(
        lambda: gym.make(ga_drive_env.ENV_ID, scenario="traffic", randomize=True), n_steps)}
    try:
        import highway_env  # noqa: F401  (registers racetrack-v0)
    except ImportError:
        out["racetrack_steps_per_s"] = None
        return out
    os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
    gym.register_envs(highway_env)
    out["racetrack_steps_per_s"] = time_steps(lambda: gym.make("racetrack-v0"), highway_steps,
                                              warmup=5)
    out["ratio"] = out["urban_lap_steps_per_s"] / out["racetrack_steps_per_s"]
    return out


def bench_vec(n_steps: int, sizes: Sequence[int] = VEC_SIZES, repeats: int = 3) -> dict:
    """Car steps/s of the batched env at each size against the single env, in the same run.

    Traffic scenario, random actions; each batch size runs about ``n_steps`` car steps (at
    least 20 batch steps). Each repeat times the single env, then every size (and the
    largest size up to 64 on one numba thread: what one core gives, so the most that all
    cores can give is that times their number); the ratio of a size is taken against the
    single env of its own repeat, and the rows give the median and range over repeats.
    """
    one_thread = max(n for n in sizes if n <= 64)
    rates: dict[tuple[int, int], list[float]] = {}
    singles = []
    for _ in range(repeats):
        single = time_steps(lambda: gym.make(ga_drive_env.ENV_ID, scenario="traffic"), n_steps)
        singles.append(single)
        threads = numba.get_num_threads()
        runs = [(n, threads) for n in sizes] + ([(one_thread, 1)] if threads > 1 else [])
        for n, n_threads in runs:
            numba.set_num_threads(n_threads)
            try:
                rate = time_vector_steps(
                    lambda n=n: gym.make_vec(ga_drive_env.ENV_ID, num_envs=n,
                                             vectorization_mode="vector_entry_point",
                                             scenario="traffic"),
                    max(20, n_steps // n))
            finally:
                numba.set_num_threads(threads)
            rates.setdefault((n, n_threads), []).append(rate / single)
    rows = [{"num_envs": n, "threads": t, "ratio": float(np.median(r)),
             "ratio_min": float(min(r)), "ratio_max": float(max(r))}
            for (n, t), r in rates.items()]
    return {"single_steps_per_s": float(np.median(singles)), "repeats": repeats,
            "vector": rows}


def bench_planner(n_plans: int) -> list[dict]:
    """Plans/s of GA-MPC and MPPI at default sizes, on all cores and on one core."""
    rows = []
    for threads in (os.cpu_count(), 1):
        for planner in PLANNERS:
            rows.append(asdict(time_plans(planner, n_plans=n_plans, n_threads=threads)))
    return rows


def _realtime_row(policy: str, n_threads: int, busy: int) -> dict:
    return asdict(time_closed_loop(policy, n_threads=n_threads, busy=busy))


def bench_realtime(policy: str = "ga-mpc") -> list[dict]:
    """Plan times of a lap at 8 m/s, idle and with one burner process per core.

    All cores and one thread, each configuration in a fresh process (numba's threads and
    threading layer are per process).
    """
    cores = os.cpu_count() or 1
    rows = []
    for busy in (0, cores):
        for threads in sorted({cores, 1}, reverse=True):
            with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
                rows.append(pool.submit(_realtime_row, policy, threads, busy).result())
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; prints a table and writes JSON with ``--json``."""
    p = CommandParser(prog="ga-drive-benchmark", description=__doc__)
    p.add_argument("what", choices=["env", "vec", "planner", "realtime"])
    p.add_argument("--steps", type=int, default=20_000, help="UrbanLap steps to time")
    p.add_argument("--highway-steps", type=int, default=300, help="racetrack-v0 steps to time")
    p.add_argument("--plans", type=int, default=200, help="plans to time per planner")
    p.add_argument("--repeats", type=int, default=3,
                   help="vec: timings of every size, each against its own single env")
    p.add_argument("--policy", default="ga-mpc", help="realtime: the policy driving the lap")
    p.add_argument("--json", type=Path, help="also write the figures here")
    args = p.parse_args(argv)
    if args.what == "env":
        result = bench_env(args.steps, args.highway_steps)
        print(f"UrbanLap-v0     {result['urban_lap_steps_per_s']:12.0f} steps/s")
        if result.get("racetrack_steps_per_s"):
            print(f"racetrack-v0    {result['racetrack_steps_per_s']:12.1f} steps/s")
            print(f"ratio           {result['ratio']:12.0f} x")
        else:
            print("racetrack-v0    highway-env not installed")
    elif args.what == "vec":
        if args.repeats < 1:
            p.error(f"--repeats must be >= 1, got {args.repeats}")
        result = bench_vec(args.steps, repeats=args.repeats)
        print(f"single gym.make env: {result['single_steps_per_s']:.0f} steps/s (median of "
              f"{args.repeats}); batched env, car steps/s over the single env's:")
        print(f"{'env':18s} {'threads':>7s} {'x single':>9s} {'range':>12s}")
        for row in result["vector"]:
            print(f"{'make_vec N = ' + str(row['num_envs']):18s} {row['threads']:7d} "
                  f"{row['ratio']:9.1f} {row['ratio_min']:5.1f}-{row['ratio_max']:<5.1f}")
    elif args.what == "realtime":
        result = {"runs": bench_realtime(args.policy)}
        print(f"{'machine':26s} {'threads':>7s} {'mean ms':>8s} {'p95 ms':>7s} {'max ms':>7s} "
              f"{'RTF':>6s}  termination")
        for row in result["runs"]:
            machine = (f"busy ({row['busy_processes']} burners)" if row["busy_processes"]
                       else "idle")
            print(f"{machine:26s} {row['n_threads']:7d} {row['mean_ms']:8.2f} "
                  f"{row['p95_ms']:7.2f} {row['max_ms']:7.2f} {row['real_time_factor']:6.2f}  "
                  f"{row['termination']}")
    else:
        result = {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count(),
                  "planners": bench_planner(args.plans)}
        print(f"{'planner':8s} {'threads':>7s} {'plans/s':>9s} {'ms/plan':>8s} "
              f"{'rollout ms':>10s} {'other ms':>9s}")
        for row in result["planners"]:
            print(f"{row['planner']:8s} {row['n_threads']:7d} {row['plans_per_s']:9.0f} "
                  f"{row['ms_per_plan']:8.2f} {row['rollout_ms']:10.2f} "
                  f"{row['bookkeeping_ms']:9.2f}")
    if args.json:
        args.json.write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
