"""Episodes in order, serially or in a spawn process pool with one numba thread per worker.

Each worker runs its planner's numba kernels single-threaded: with the default (all cores)
two workers on a 2-core machine ran four threads, and a GA-MPC plan took 11-56 ms instead
of 3 ms. Results do not depend on the worker count: every episode is seeded and built from
scratch, and a plan is identical for any thread count.

Ctrl-C stops a run within seconds: workers ignore SIGINT (no tracebacks from them), the
pool's pending jobs are cancelled and its running workers terminated, and the results
finished so far are returned in job order with ``interrupted`` set.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

import numba
from tqdm.auto import tqdm


def _worker_init() -> None:
    numba.set_num_threads(1)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C


def worker_count(requested: int, n_jobs: int) -> int:
    """Processes actually started: ``requested`` capped at the jobs and the cores (>= 1)."""
    return max(1, min(requested, n_jobs, os.cpu_count() or 1))


class JobResults(list):
    """Results of :func:`run_jobs` in job order; ``interrupted`` when Ctrl-C cut it short."""

    def __init__(self, results=(), interrupted: bool = False) -> None:
        super().__init__(results)
        self.interrupted = interrupted


def run_jobs(fn: Callable, jobs: Sequence[tuple], workers: int, labels: Sequence[str],
             progress: bool = True,
             on_result: Callable[[int, object], None] | None = None) -> JobResults:
    """``[fn(*job) for job in jobs]`` with a tqdm bar; in a pool if more than one worker.

    Args:
        fn: a module-level function (picklable for the pool).
        jobs: argument tuples, one per call.
        workers: processes requested; capped by :func:`worker_count`, 1 runs in this process.
        labels: one short description per job, shown on the bar when serial.
        progress: show the bar.
        on_result: called as ``on_result(job index, result)`` as each job finishes (in
            finishing order), e.g. to append a row to a file.

    Returns:
        The finished results in job order (all of them unless interrupted).
    """
    bar = tqdm(total=len(jobs), desc="episodes", unit="ep", disable=not progress)
    done: dict[int, object] = {}

    def finish(index: int, result: object) -> None:
        done[index] = result
        if on_result is not None:
            on_result(index, result)
        bar.update()

    interrupted = False
    n_workers = worker_count(workers, len(jobs))
    try:
        if n_workers == 1:
            for index, (job, label) in enumerate(zip(jobs, labels, strict=True)):
                bar.set_postfix_str(label)
                finish(index, fn(*job))
        else:
            # spawn, not fork: numba's threads may already run in this process
            pool = ProcessPoolExecutor(n_workers, mp_context=multiprocessing.get_context("spawn"),
                                       initializer=_worker_init)
            try:
                futures = {pool.submit(fn, *job): i for i, job in enumerate(jobs)}
                pending = set(futures)
                while pending:
                    finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                    for future in sorted(finished, key=futures.get):
                        finish(futures[future], future.result())
            except KeyboardInterrupt:
                for process in list(getattr(pool, "_processes", {}).values()):
                    process.terminate()
                pool.shutdown(wait=False, cancel_futures=True)
                raise
            pool.shutdown()
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bar.close()
    return JobResults([done[i] for i in sorted(done)], interrupted)
