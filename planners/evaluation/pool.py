"""Jobs in order, serially, in a spawn process pool or as Ray tasks, one numba thread each.

Each worker runs its planner's numba kernels single-threaded by default: with numba's
default (all cores) two workers on a 2-core machine ran four threads, and a GA-MPC plan took
11-56 ms instead of 3 ms. The same holds for a serial run on a busy machine (another sweep,
a training run), so one thread is the default there too; ``threads`` sets another count.
Results do not depend on the backend, the worker count or the thread count: every episode
is seeded and built from scratch, and a plan is identical for any thread count.

Failures: a job that raises is recorded as a :class:`~planners.evaluation.jobs.JobFailure`
naming its label (its configuration) and does not stop the others. A pool worker that dies
(killed, out of memory) breaks the pool; the unfinished jobs then run again in a new pool, up to
:data:`POOL_RETRIES` times. Ray retries a task whose worker died itself
(:mod:`planners.evaluation.ray_backend`); neither backend retries a job that raised.

Ctrl-C stops a run within seconds: workers ignore SIGINT from their start (no tracebacks from
them), pending jobs are cancelled and running workers terminated, and the results finished
so far are returned in job order with ``interrupted`` set.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

import numba
from tqdm.auto import tqdm

from planners.evaluation.jobs import (
    DEFAULT_THREADS,
    JobResults,
    JobSink,
    set_numba_threads,
)

BACKENDS = ("pool", "ray")
"""Backends of :func:`run_jobs`: ``"pool"`` (this process or a spawn pool) and ``"ray"``."""
POOL_RETRIES = 2
"""New pools started for the unfinished jobs after a worker died."""


def _worker_init(threads: int = DEFAULT_THREADS) -> None:
    set_numba_threads(threads)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C


def worker_count(requested: int, n_jobs: int) -> int:
    """Processes actually started: ``requested`` capped at the jobs and the cores (>= 1)."""
    return max(1, min(requested, n_jobs, os.cpu_count() or 1))


def numba_cache_is_cold(kernels: Sequence[Callable]) -> bool:
    """True when a ``cache=True`` kernel among ``kernels`` has no cache index on disk yet.

    Numba writes one index file per kernel (next to its module, or under
    ``NUMBA_CACHE_DIR``) on its first compilation, named after the kernel and its line, and
    stamped with its source file; a missing index, or one of an older source, means this run
    compiles it: a cheap "first run" test (it does not see edits to the kernels a kernel
    calls). Plain functions (``NUMBA_DISABLE_JIT=1``) count as warm.
    """
    for kernel in kernels:
        cache_file = getattr(getattr(kernel, "_cache", None), "_cache_file", None)
        index = getattr(cache_file, "_index_path", None)
        if index is None:
            continue
        if not os.path.exists(index):
            return True
        try:  # an index written for an older source file is read as empty
            if not cache_file._load_index():
                return True
        except Exception:  # numba internals changed: the file's presence decides
            continue
    return False


def check_backend(backend: str, threads: int | None = None) -> None:
    """ValueError unless ``backend`` is one of :data:`BACKENDS` and ``threads`` is >= 1."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if threads is not None and (isinstance(threads, bool) or not isinstance(threads, int)
                                or threads < 1):
        raise ValueError(f"threads must be an integer >= 1, got {threads!r}")


def run_jobs(fn: Callable, jobs: Sequence[tuple], workers: int, labels: Sequence[str],
             progress: bool = True,
             on_result: Callable[[int, object], None] | None = None, *,
             backend: str = "pool", ray_address: str | None = None,
             threads: int | None = None) -> JobResults:
    """``[fn(*job) for job in jobs]`` with a tqdm bar; in a pool, on Ray, or in this process.

    Args:
        fn: a module-level function (picklable for the pool and Ray).
        jobs: argument tuples, one per call.
        workers: ``"pool"``: processes requested, capped by :func:`worker_count` (1 runs in
            this process). ``"ray"``: tasks running at once, and the CPUs of the local Ray
            started when there is no cluster (capped at the cores).
        labels: one short description per job (its configuration), shown on the bar and in
            failures.
        progress: show the bar.
        on_result: called as ``on_result(job index, result)`` as each job finishes (in
            finishing order), e.g. to append a row to a file.
        backend: ``"pool"`` or ``"ray"`` (:mod:`planners.evaluation.ray_backend`).
        ray_address: ``"ray"``: the cluster to use (default ``RAY_ADDRESS``, else a local Ray
            started and stopped here).
        threads: numba threads per job (default :data:`DEFAULT_THREADS`).

    Returns:
        The finished results in job order (all of them unless interrupted or failed), with
        ``interrupted``, ``failures`` and ``indices``.

    Raises:
        ValueError: an unknown backend or a bad thread count.
        ImportError: ``"ray"`` without the ray extra (the message names the install command).
    """
    check_backend(backend, threads)
    threads = DEFAULT_THREADS if threads is None else threads
    if backend == "ray":
        from planners.evaluation import ray_backend

        ray_backend.import_ray()  # the install hint before the bar
    bar = tqdm(total=len(jobs), desc="episodes", unit="ep", disable=not progress)
    sink = JobSink(labels, bar, on_result)
    interrupted = False
    try:
        if backend == "ray":
            ray_backend.run_tasks(fn, jobs, sink, workers=workers, threads=threads,
                                  address=ray_address)
        elif worker_count(workers, len(jobs)) == 1:
            _run_serial(fn, jobs, sink, threads)
        else:
            _run_pool(fn, jobs, sink, worker_count(workers, len(jobs)), threads)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bar.close()
    return sink.results(interrupted)


def _run_serial(fn: Callable, jobs: Sequence[tuple], sink: JobSink, threads: int) -> None:
    previous = set_numba_threads(threads)
    try:
        for index, job in enumerate(jobs):
            sink.bar.set_postfix_str(sink.labels[index])
            try:
                result = fn(*job)
            except Exception as err:  # reported with its configuration
                sink.fail(index, err)
            else:
                sink.finish(index, result)
    finally:
        numba.set_num_threads(previous)


def _run_pool(fn: Callable, jobs: Sequence[tuple], sink: JobSink, n_workers: int,
              threads: int) -> None:
    todo = list(range(len(jobs)))
    for attempt in range(POOL_RETRIES + 1):
        todo = _pool_pass(fn, jobs, todo, sink, n_workers, threads,
                          last=attempt == POOL_RETRIES)
        if not todo:
            return


def _pool_pass(fn: Callable, jobs: Sequence[tuple], todo: Sequence[int], sink: JobSink,
               n_workers: int, threads: int, last: bool) -> list[int]:
    """Run the jobs ``todo`` in a new pool; the ones a dead worker took with it (unless last)."""
    # spawn, not fork: numba's threads may already run in this process
    pool = ProcessPoolExecutor(min(n_workers, len(todo)),
                               mp_context=multiprocessing.get_context("spawn"),
                               initializer=_worker_init, initargs=(threads,))
    lost: list[int] = []
    try:
        # workers are started by submit(): started with SIGINT ignored, a Ctrl-C during their
        # imports cannot print a traceback from them
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            futures = {pool.submit(fn, *jobs[i]): i for i in todo}
        finally:
            signal.signal(signal.SIGINT, previous)
        pending = set(futures)
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in sorted(finished, key=futures.get):
                index = futures[future]
                try:
                    result = future.result()
                except BrokenProcessPool as err:
                    if last:
                        sink.fail(index, err, f"a worker process died (the pool was "
                                              f"restarted {POOL_RETRIES} times)")
                    else:
                        lost.append(index)
                except Exception as err:  # reported with its configuration
                    sink.fail(index, err)
                else:
                    sink.finish(index, result)
    except KeyboardInterrupt:
        processes = list((getattr(pool, "_processes", None) or {}).values())
        for process in processes:
            process.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        deadline = time.monotonic() + 1.0
        for process in processes:  # reaped, within a second at most
            process.join(timeout=max(0.0, deadline - time.monotonic()))
        raise
    pool.shutdown()
    return lost
