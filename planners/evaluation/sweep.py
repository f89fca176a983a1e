"""A sweep run into a folder of its own: the run options, and the one pipeline of both envs.

:func:`run_sweep` takes a sweep (:class:`~planners.evaluation.episode.EvalConfig` on our env,
or :class:`~planners.evaluation.highway.HighwayEvalConfig` on a highway-env scene; each
episode's env comes from its :class:`~planners.evaluation.episode.EpisodeSpec`) and a
:class:`RunOptions` (where, on what, what besides the metrics), and runs it:

1. the Ray of a ``backend="ray"`` run is started (or joined) and the run folder made;
2. ``config.json`` is written, then every episode's metric row is appended to
   ``metrics.csv`` as it finishes;
3. ``metrics.json`` and ``metrics.csv`` (in sweep order) and ``summary.md`` are written, and
   the failed episodes listed (``failures.json``);
4. unless interrupted: the figures (our env: the comparison figures and top views; highway:
   a top view per policy), the GIF (``video``) and the table to print.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from ga_drive_env.tracks.track import load_track
from planners.errors import ConfigError
from planners.evaluation.episode import EvalConfig, Sweep, evaluate, record_frames
from planners.evaluation.highway import (
    HighwayEvalConfig,
    policy_table,
    write_highway_summary,
    write_top_views,
)
from planners.evaluation.jobs import DEFAULT_THREADS, JobResults
from planners.evaluation.metrics import METRICS, SUITE_METRICS, Metric
from planners.evaluation.plots import write_failure_views, write_figures
from planners.evaluation.pool import BACKENDS, numba_cache_is_cold, worker_count
from planners.evaluation.provenance import provenance
from planners.evaluation.report import (
    PORTABLE_NAME,
    MetricsAppender,
    markdown_table,
    portable,
    write_config,
    write_gif,
    write_metrics,
    write_summary,
)
from planners.evaluation.suite_report import suite_summary
from planners.extras import missing_extra

Log = Callable[[str], None]
"""Where status lines go (the command: stderr)."""
MAX_NAME = 200
"""Longest run folder name (file systems take 255 bytes; the ``-N`` suffix needs a few)."""


@dataclass(frozen=True)
class RunOptions:
    """How a sweep is run and what it writes besides the metrics (not what it runs)."""

    out: Path = Path("results")
    """Parent folder of the run folder."""
    run_name: str | None = None
    """The run folder under ``out``, a :data:`PORTABLE_NAME` of at most :data:`MAX_NAME`
    characters; None: scenarios_policies_seeds_time (:func:`run_name`). A folder that exists
    gets a suffix -2, -3, ... unless ``overwrite``."""
    overwrite: bool = False
    """Write into an existing ``run_name`` folder instead of a new one (needs ``run_name``)."""
    workers: int | None = None
    """Pool: processes (None: 1; capped at min(episodes, cores)); Ray: tasks at once (None:
    the cores of a local Ray, no limit on a cluster)."""
    backend: str = "pool"
    """One of :data:`~planners.evaluation.pool.BACKENDS`."""
    ray_address: str | None = None
    """Ray: the cluster's HEAD:PORT (None: ``RAY_ADDRESS``, else a local Ray)."""
    threads: int | None = None
    """numba threads of each episode (None: :data:`~planners.evaluation.jobs.DEFAULT_THREADS`)."""
    figures: bool = True
    """Write the PNG figures."""
    video: bool = False
    """Write a GIF of the first episode (our env only)."""
    progress: bool = True
    """Show a progress bar."""

    def __post_init__(self) -> None:
        """Check every field before any work (ConfigError naming it)."""
        owner = "RunOptions"
        if self.run_name is not None:
            name = self.run_name
            if (not PORTABLE_NAME.fullmatch(name) or name in (".", "..")
                    or len(name) > MAX_NAME):
                raise ConfigError(owner, "run_name", f"must be a portable folder name: "
                                  f"letters, digits, '-', '_' and '.' only, not '.' or '..', "
                                  f"at most {MAX_NAME} characters, got {name!r}")
        elif self.overwrite:
            raise ConfigError(owner, "overwrite", "needs a run_name, the folder to write into "
                              "again (without one every run gets a new folder), got "
                              "run_name=None")
        if self.backend not in BACKENDS:
            raise ConfigError(owner, "backend", f"must be one of {BACKENDS}, got "
                                                f"{self.backend!r}")
        if self.workers is not None and (isinstance(self.workers, bool) or self.workers < 1):
            raise ConfigError(owner, "workers", f"must be >= 1, got {self.workers}")
        if self.threads is not None:
            import numba

            top = numba.config.NUMBA_NUM_THREADS
            if self.threads < 1 or (self.backend == "pool" and self.threads > top):
                raise ConfigError(owner, "threads", f"must be in [1, {top}] (numba's threads "
                                                    f"on this machine), got {self.threads}")
        if self.backend != "ray" and self.ray_address:
            raise ConfigError(owner, "ray_address", "only applies to backend 'ray'")
        if self.backend == "ray":
            missing = missing_extra("ray", "the ray backend")
            if missing:
                raise ConfigError(owner, "backend", missing, refused=True)

    @property
    def job_threads(self) -> int:
        """Numba threads of each episode."""
        return self.threads or DEFAULT_THREADS

    @property
    def cluster(self) -> str | None:
        """The Ray cluster a ``ray`` run joins (``ray_address``, else ``RAY_ADDRESS``)."""
        if self.backend != "ray":
            return None
        return self.ray_address or os.environ.get("RAY_ADDRESS") or None

    def sweep_workers(self, n_jobs: int) -> int:
        """``workers``, or the backend's default (pool: 1; local Ray: the cores; cluster: all)."""
        if self.workers is not None:
            return self.workers
        if self.backend == "pool":
            return 1
        return n_jobs if self.cluster else (os.cpu_count() or 1)

    def metadata(self) -> dict:
        """What ``config.json`` records of the options (``extra``): backend, threads, cluster."""
        extra = {"backend": self.backend, "threads": self.job_threads}
        if self.cluster:
            extra["ray_address"] = self.cluster
        return extra


@dataclass
class SweepOutcome:
    """What :func:`run_sweep` did."""

    results: JobResults
    """The finished episodes, with ``interrupted`` and ``failures``."""
    run_dir: Path
    """The run folder."""
    files: list[Path]
    """Every file this run wrote into it, once each (a reused folder may hold others)."""
    table: str | None
    """The summary table to print (None when interrupted or nothing finished)."""


def create_run_dir(out: Path, name: str, overwrite: bool = False) -> Path:
    """A new folder ``out/name`` (``name-2``, ``name-3``, ... if taken); OSError if unwritable.

    With ``overwrite`` an existing ``out/name`` is used as it is. Creating the folder is the
    test for "taken", so two runs starting in the same second get two folders.
    """
    out.mkdir(parents=True, exist_ok=True)
    if overwrite:
        run_dir = out / name
        run_dir.mkdir(exist_ok=True)
    else:
        for k in range(1, 10_000):
            run_dir = out / (name if k == 1 else f"{name}-{k}")
            try:
                run_dir.mkdir()
                break
            except FileExistsError:
                continue
        else:
            raise FileExistsError(f"{out / name}-2 to -9999 exist")
    probe = run_dir / ".write_test"
    probe.write_text("")
    probe.unlink()
    return run_dir


def run_name(places: Sequence[str], policies: Sequence[str], seeds: Sequence[int]) -> str:
    """``places_policies_seed<seeds>_<YYYYmmdd-HHMMSS>``, a :data:`PORTABLE_NAME`.

    Without seeds (a suite run: its places say how many episodes) the seed part is left out.

    The items of each list are joined by ``.``, other characters than the portable ones
    become ``-`` (``ga-mpc:n_pop=100`` is ``ga-mpc-n_pop-100``), and the part before the time
    is cut to keep the name within :data:`MAX_NAME` characters.
    """
    stamp = time.strftime("%Y%m%d-%H%M%S")
    seed_part = f"_seed{'.'.join(map(str, seeds))}" if seeds else ""
    described = portable(f"{'.'.join(places)}_{'.'.join(policies)}{seed_part}")
    return f"{described[:MAX_NAME - len(stamp) - 1]}_{stamp}"


def execution_line(options: RunOptions, n_jobs: int, workers: int, ray_info=None) -> str:
    """What the sweep runs on: workers started (and why), or the Ray it uses."""
    threads = options.job_threads
    per = f"{threads} numba thread{'s' if threads > 1 else ''} each"
    noun = f"{n_jobs} episode{'s' if n_jobs > 1 else ''}"
    if ray_info is not None:
        limit = "" if workers >= n_jobs else f", at most {workers} at once"
        return f"running {noun} as Ray tasks on {ray_info.describe()}{limit}, {per}"
    used = worker_count(workers, n_jobs)
    why = ("" if options.workers is None or used == options.workers else
           f" (--workers {options.workers} capped at min(episodes, cores) = {used})")
    where = "in this process" if used == 1 else f"in {used} worker processes"
    return f"running {noun} {where}{why}, {per}"


def cold_kernels(policies: Sequence[str]) -> bool:
    """True when the numba cache lacks the env's or a used planner's main kernel."""
    from ga_drive_env.kernels.episode import env_step

    kernels = [env_step]
    names = {p.partition(":")[0] for p in policies}
    if "ga-mpc" in names:
        from planners.kernels.ga import plan

        kernels.append(plan)
    if "mppi" in names:
        from planners.kernels.population import evaluate_population

        kernels.append(evaluate_population)
    return numba_cache_is_cold(kernels)


def _table(config: Sweep) -> tuple[Metric, ...]:
    """The metric columns of the sweep's rows (a suite's have its episode and layout)."""
    return SUITE_METRICS if getattr(config, "suite", None) else METRICS


def _ray_session(options: RunOptions, workers: int):
    """The Ray of a ``ray`` run (a null context for the pool)."""
    if options.backend != "ray":
        return contextlib.nullcontext()
    from planners.evaluation.ray_backend import session

    return session(options.ray_address, num_cpus=workers * options.job_threads)


def _places(config: Sweep) -> tuple[str, ...]:
    """What the run folder's name says the sweep drove on (a suite: its name and size)."""
    if isinstance(config, HighwayEvalConfig):
        return (config.bridge.env_id,)
    if config.suite is not None:
        return (f"{config.suite}-{len(config.episodes()) // len(config.policies)}",)
    return config.scenarios


def _report_failures(results: JobResults, n_jobs: int, run_dir: Path, log: Log) -> list[Path]:
    """failures.json and a line per failed episode; the interruption's line; the files."""
    written = []
    if results.failures:
        path = run_dir / "failures.json"
        path.write_text(json.dumps([{"episode": f.label, "error": f.error,
                                     "traceback": f.traceback} for f in results.failures],
                                   indent=2))
        written.append(path)
        log(f"{len(results.failures)} of {n_jobs} episodes failed (tracebacks in {path}):")
        for failure in results.failures:
            log(f"  {failure}")
    if results.interrupted:
        log(f"interrupted: {len(results)} of {n_jobs} episodes finished; their rows are in "
            f"{run_dir / 'metrics.csv'}")
    return written


def _write_summary(config: Sweep, results: JobResults, run_dir: Path, title: str) -> Path:
    if isinstance(config, HighwayEvalConfig):
        return write_highway_summary(results, run_dir, title)
    if config.suite is not None:
        path = run_dir / "summary.md"
        text = suite_summary([r.metrics for r in results]) if results else "No episodes."
        path.write_text(f"# {title}\n\n{text}\n")
        return path
    return write_summary([r.metrics for r in results], run_dir, title)


def _write_report(config: Sweep, results: JobResults, run_dir: Path,
                  options: RunOptions) -> tuple[list[Path], str]:
    """The finished sweep's figures (and GIF), and its table to print."""
    if isinstance(config, HighwayEvalConfig):
        files = write_top_views(results, config.bridge, run_dir) if options.figures else []
        return files, policy_table(results)
    files = []
    rows = [r.metrics for r in results]
    if options.figures:  # a suite's episodes each have their own road: its failures drawn
        files += (write_failure_views(results, run_dir) if config.suite is not None else
                  write_figures(results, load_track(config.track), run_dir))
    if options.video and not results.failures:
        _, frames = record_frames(config.episodes()[0])
        files.append(write_gif(frames, run_dir / "episode.gif", fps=10))
    return files, suite_summary(rows) if config.suite is not None else markdown_table(rows)


def run_sweep(config: Sweep, options: RunOptions, log: Log) -> SweepOutcome:
    """Run ``config`` as ``options`` say into a new run folder (steps in the module docstring).

    Raises:
        ConfigError: ``RunOptions.out`` cannot be written to, ``RunOptions.threads`` exceeds
            the largest Ray node.
        ConnectionError: no Ray cluster at the address.
        KeyboardInterrupt: outside the episodes (Ray's start-up, the figures).
    """
    n_jobs = len(config.episodes())
    workers = options.sweep_workers(n_jobs)
    changes = {"workers": workers}
    if isinstance(config, EvalConfig):
        changes["extra"] = {**options.metadata(), "provenance": provenance(), **config.extra}
    config = dataclasses.replace(config, **changes)
    if options.backend == "ray":
        log("connecting to Ray..." if options.cluster else "starting Ray...")
    with _ray_session(options, workers) as ray_info:
        if ray_info is not None and options.job_threads > ray_info.node_cpus:
            raise ConfigError("RunOptions", "threads",
                              f"{options.job_threads}: the largest node of "
                              f"{ray_info.describe()} has {ray_info.node_cpus} CPUs")
        seeds = () if getattr(config, "suite", None) else config.seeds
        name = options.run_name or run_name(_places(config), config.policies, seeds)
        try:
            run_dir = create_run_dir(options.out, name, options.overwrite)
        except OSError as err:
            raise ConfigError("RunOptions", "out", f"cannot write to {options.out}: "
                              f"{err.strerror or err}", refused=True) from None
        if run_dir.name != name:
            log(f"{options.out / name} exists: writing to {run_dir} (--overwrite to reuse it)")
        log(execution_line(options, n_jobs, workers, ray_info))
        if cold_kernels(config.policies):
            log("compiling kernels (first run only): the first episodes take longer")
        files = [write_config(config, run_dir)]
        start = time.perf_counter()
        results = evaluate(config, progress=options.progress, backend=options.backend,
                           ray_address=options.ray_address, threads=options.threads,
                           on_result=MetricsAppender(run_dir / "metrics.csv", _table(config)))
        wall = time.perf_counter() - start
    title = (f"ga-drive on highway-env {config.bridge.env_id}: {name}"
             if isinstance(config, HighwayEvalConfig) else f"ga-drive evaluation {name}")
    files += write_metrics(results, run_dir, _table(config))
    files.append(_write_summary(config, results, run_dir, title))
    files += _report_failures(results, n_jobs, run_dir, log)
    table = None
    if results and not results.interrupted:
        more, table = _write_report(config, results, run_dir, options)
        files += more
    log(f"{len(results)} of {n_jobs} episodes in {wall:.1f} s ({options.backend})")
    return SweepOutcome(results, run_dir, list(dict.fromkeys(files)), table)
