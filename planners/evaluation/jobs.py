"""What a run of jobs collects, whichever backend runs them: results, failures, threads.

:func:`planners.evaluation.pool.run_jobs` runs jobs in this process, in a process pool or
(:mod:`planners.evaluation.ray_backend`) as Ray tasks; both backends hand what each job gave
to a :class:`JobSink`, which returns it as :class:`JobResults`, and set each job's numba
threads with :func:`set_numba_threads` (:data:`DEFAULT_THREADS` unless asked otherwise: why,
in :mod:`planners.evaluation.pool`).
"""

from __future__ import annotations

import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numba
from tqdm.auto import tqdm

DEFAULT_THREADS = 1
"""numba threads per job when none are asked for (see :mod:`planners.evaluation.pool`)."""


def set_numba_threads(threads: int) -> int:
    """Set this process's numba threads (capped at numba's maximum); returns the old count."""
    previous = numba.get_num_threads()
    numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
    return previous



@dataclass(frozen=True)
class JobFailure:
    """A job that raised (or whose worker died for good): its index, label and error."""

    index: int
    """Position of the job in the ``jobs`` given to :func:`run_jobs`."""
    label: str
    """The job's label: its configuration."""
    error: str
    """One line: exception type and message."""
    traceback: str
    """The full traceback (from the worker when it ran there)."""

    def __str__(self) -> str:
        return f"{self.label}: {self.error}"


def job_failure(index: int, label: str, err: BaseException, details: str | None = None
                ) -> JobFailure:
    """A :class:`JobFailure` of ``err``; ``details`` replaces its formatted traceback."""
    first = str(err).strip().splitlines()
    error = f"{type(err).__name__}: {first[0]}" if first else type(err).__name__
    text = details if details is not None else "".join(traceback.format_exception(err))
    return JobFailure(index, label, error, text)


class JobResults(list):
    """Results of :func:`run_jobs` in job order.

    Attributes:
        interrupted: Ctrl-C cut the run short.
        failures: the jobs that failed, in job order.
        indices: the job index of each result.
    """

    def __init__(self, results=(), interrupted: bool = False,
                 failures: Sequence[JobFailure] = (), indices: Sequence[int] | None = None
                 ) -> None:
        super().__init__(results)
        self.interrupted = interrupted
        self.failures = sorted(failures, key=lambda f: f.index)
        self.indices = list(range(len(self))) if indices is None else list(indices)


class JobSink:
    """Collects finished and failed jobs of a run, updates the bar, calls ``on_result``."""

    def __init__(self, labels: Sequence[str], bar: tqdm,
                 on_result: Callable[[int, object], None] | None = None) -> None:
        self.labels = list(labels)
        self.bar = bar
        self.on_result = on_result
        self.done: dict[int, object] = {}
        self.failures: dict[int, JobFailure] = {}

    def finish(self, index: int, result: object) -> None:
        """Job ``index`` returned ``result``."""
        self.done[index] = result
        self.bar.update()
        if self.on_result is not None:
            self.on_result(index, result)

    def fail(self, index: int, err: BaseException, details: str | None = None) -> None:
        """Job ``index`` failed with ``err`` (``details``: its traceback text, if not err's)."""
        self.failures[index] = job_failure(index, self.labels[index], err, details)
        self.bar.update()
        self.bar.set_postfix_str(f"{len(self.failures)} failed", refresh=False)

    def results(self, interrupted: bool) -> JobResults:
        """What was collected, in job order."""
        order = sorted(self.done)
        return JobResults([self.done[i] for i in order], interrupted,
                          list(self.failures.values()), order)
