"""Episodes in order, serially or in a spawn process pool with one numba thread per worker.

Each worker runs its planner's numba kernels single-threaded: with the default (all cores)
two workers on this 2-core machine ran four threads, and a GA-MPC plan took 11-56 ms instead
of 3 ms. Results do not depend on the worker count: every episode is seeded and built from
scratch, and a plan is identical for any thread count.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor

import numba
from tqdm.auto import tqdm


def _one_numba_thread() -> None:
    numba.set_num_threads(1)


def run_jobs(fn: Callable, jobs: Sequence[tuple], workers: int, labels: Sequence[str],
             progress: bool = True) -> list:
    """``[fn(*job) for job in jobs]`` with a tqdm bar; in a pool of ``workers`` if above 1.

    Args:
        fn: a module-level function (picklable for the pool).
        jobs: argument tuples, one per call.
        workers: processes; 1 runs in this process.
        labels: one short description per job, shown on the bar when serial.
        progress: show the bar.
    """
    bar = tqdm(total=len(jobs), desc="episodes", unit="ep", disable=not progress)
    results = []
    try:
        if workers == 1:
            for job, label in zip(jobs, labels, strict=True):
                bar.set_postfix_str(label)
                results.append(fn(*job))
                bar.update()
        else:
            # spawn, not fork: numba's OpenMP threads may already run in this process
            context = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(workers, mp_context=context,
                                     initializer=_one_numba_thread) as pool:
                for future in [pool.submit(fn, *job) for job in jobs]:
                    results.append(future.result())
                    bar.update()
    finally:
        bar.close()
    return results
