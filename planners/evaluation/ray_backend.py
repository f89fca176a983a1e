"""Jobs as Ray tasks: on a local Ray started for the run, or on an existing cluster.

``run_jobs(..., backend="ray")`` (:mod:`planners.evaluation.pool`) lands here. Each job is
one task reserving ``threads`` CPUs and running numba with that many threads (1 by default,
as in the pool). Results come back as tasks finish (``ray.wait``), so the progress bar and
``on_result`` see them at once, and the caller gets them in job order as from the pool.

Where the tasks run:

* a Ray already initialised in this process (a notebook, a test) is used as it is;
* else ``address`` (``--ray-address``) or the ``RAY_ADDRESS`` variable names a cluster to
  connect to (``ray start --head`` on one machine, ``ray start --address=HEAD:PORT`` on the
  others; docs/ray.md);
* else a local Ray with ``workers`` CPUs (capped at the cores) is started and, at the end,
  stopped.

Failures: a task that raises is not retried (a configuration error fails the same way
twice) and is reported by its label; a task whose worker process or node died is retried up
to :data:`MAX_RETRIES` times. Ctrl-C cancels the remaining tasks (running ones are killed)
and keeps the finished results.

Ray is an optional extra (``pip install -e '.[ray]'``), imported only here and only when
this backend is asked for.
"""

from __future__ import annotations

import itertools
import logging
import os
import socket
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import NamedTuple

from planners.evaluation.jobs import JobSink, set_numba_threads
from planners.extras import requirement

INSTALL_HINT = requirement("ray", "the ray backend")
"""The one line shown when Ray is not installed."""
MAX_RETRIES = 2
"""Retries of a task whose worker or node died (never of one that raised)."""
CONNECT_TIMEOUT_S = 3.0
"""A cluster address must accept a TCP connection within this time [s]."""
POLL_S = 0.2
"""Longest wait for finished tasks before looking again (Ctrl-C is seen at once) [s]."""


class RaySession(NamedTuple):
    """The Ray a run uses."""

    address: str
    """GCS address of the cluster."""
    started: bool
    """A local Ray started for this run (stopped at its end)."""
    cpus: int
    """CPUs of the cluster, all nodes together."""
    nodes: int
    """Live nodes."""
    node_cpus: int
    """CPUs of the largest node (a task needing more never runs)."""

    def describe(self) -> str:
        """One line for the run's output."""
        where = "a local Ray" if self.started else f"the Ray cluster at {self.address}"
        nodes = "" if self.nodes == 1 else f" on {self.nodes} nodes"
        return f"{where} ({self.cpus} CPUs{nodes})"


def import_ray():
    """The ``ray`` module; ImportError with :data:`INSTALL_HINT` when it is missing."""
    try:
        import ray
    except ImportError:
        raise ImportError(INSTALL_HINT) from None
    return ray


def resolve_address(address: str | None = None) -> str | None:
    """``address``, else ``RAY_ADDRESS``, else None (a local Ray is started)."""
    return address or os.environ.get("RAY_ADDRESS") or None


def check_reachable(address: str, timeout: float = CONNECT_TIMEOUT_S) -> None:
    """ConnectionError unless ``HOST:PORT`` accepts a TCP connection within ``timeout``.

    Ray itself waits minutes for an address with nothing behind it. ``auto`` and ``ray://``
    addresses are not checked.
    """
    if address == "auto" or "://" in address:
        return
    host, sep, port = address.rpartition(":")
    if not sep or not port.isdigit():
        raise ConnectionError(f"Ray address must be HOST:PORT, got {address!r}")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout):
            pass
    except OSError as err:
        raise ConnectionError(f"no Ray cluster at {address} ({err.strerror or err}); start one "
                              "with 'ray start --head' or leave --ray-address out for a local "
                              "Ray") from None


@contextmanager
def session(address: str | None = None, num_cpus: int | None = None) -> Iterator[RaySession]:
    """Ray for the enclosed runs: the caller's, a cluster's, or a local one started here.

    Args:
        address: cluster address (default ``RAY_ADDRESS``; none: start a local Ray).
        num_cpus: CPUs of a local Ray (default: all cores; capped at the cores).

    Raises:
        ImportError: with :data:`INSTALL_HINT`.
        ConnectionError: no cluster at the address.
    """
    ray = import_ray()
    if ray.is_initialized():
        yield _describe(ray, started=False)
        return
    address = resolve_address(address)
    options = {"log_to_driver": False, "logging_level": logging.WARNING}
    if address is None:
        cores = os.cpu_count() or 1
        cpus = max(1, min(num_cpus or cores, cores))
        ray.init(address="local", num_cpus=cpus, include_dashboard=False, **options)
    else:
        check_reachable(address)
        try:
            ray.init(address=address, **options)
        except (ConnectionError, RuntimeError) as err:
            raise ConnectionError(f"cannot connect to the Ray cluster at {address}: "
                                  f"{str(err).splitlines()[0] if str(err) else err}") from None
    try:
        yield _describe(ray, started=address is None)
    finally:
        ray.shutdown()


def _describe(ray, started: bool) -> RaySession:
    nodes = [n for n in ray.nodes() if n.get("Alive")]
    cpus = int(ray.cluster_resources().get("CPU", 0))
    node_cpus = max((int(n.get("Resources", {}).get("CPU", 0)) for n in nodes), default=0)
    address = ray.get_runtime_context().gcs_address
    return RaySession(address=address, started=started, cpus=cpus, nodes=len(nodes),
                      node_cpus=node_cpus)


def _run_task(fn: Callable, threads: int, job: tuple):
    """The body of every task: ``fn(*job)`` with ``threads`` numba threads."""
    set_numba_threads(threads)
    return fn(*job)


def run_tasks(fn: Callable, jobs: Sequence[tuple], sink: JobSink, workers: int, threads: int,
              address: str | None = None) -> None:
    """Run ``fn(*job)`` for every job as a Ray task; results and failures go to ``sink``.

    Args:
        fn: a module-level function, importable on the Ray workers.
        jobs: argument tuples.
        sink: collects results and failures (:class:`planners.evaluation.jobs.JobSink`).
        workers: tasks running at once at most (also the CPUs of a local Ray started here);
            when the Ray has no more CPUs than that, as many more wait queued in Ray.
        threads: CPUs reserved by, and numba threads of, each task.
        address: as for :func:`session`.

    Raises:
        KeyboardInterrupt: after cancelling the remaining tasks.
        ValueError: a task needs more CPUs than the cluster has.
    """
    ray = import_ray()
    with session(address, num_cpus=max(threads, workers * threads)) as info:
        if threads > info.node_cpus:
            raise ValueError(f"each task needs {threads} CPUs (threads), the largest node of "
                             f"{info.describe()} has {info.node_cpus}")
        task = ray.remote(_run_task).options(num_cpus=threads, max_retries=MAX_RETRIES,
                                             retry_exceptions=False)
        waiting = iter(range(len(jobs)))
        pending: dict = {}

        def submit(n: int) -> None:
            for index in itertools.islice(waiting, n):
                pending[task.remote(fn, threads, jobs[index])] = index

        # when the Ray's CPUs already bound the tasks at once to ``workers``, keep as many
        # queued behind them, so a worker starts its next task without waiting for us
        bounded = info.cpus <= max(1, workers) * threads
        submit(max(1, workers) * (2 if bounded else 1))
        try:
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1, timeout=POLL_S)
                if ready:  # and any others finished meanwhile
                    ready, _ = ray.wait(list(pending), num_returns=len(pending), timeout=0)
                for ref in sorted(ready, key=pending.get):
                    _collect(ray, ref, pending.pop(ref), sink)
                submit(len(ready))
        except KeyboardInterrupt:
            for ref in pending:
                ray.cancel(ref, force=True)
            raise


def _collect(ray, ref, index: int, sink: JobSink) -> None:
    errors = ray.exceptions
    try:
        result = ray.get(ref)
    except errors.RayTaskError as err:  # the job raised: its own exception and traceback
        cause = err.cause if isinstance(getattr(err, "cause", None), BaseException) else err
        sink.fail(index, cause, str(err))
    except errors.RayError as err:  # worker or node died (after the retries), cancelled
        sink.fail(index, err, f"{type(err).__name__} after up to {MAX_RETRIES} retries: {err}")
    else:
        sink.finish(index, result)
