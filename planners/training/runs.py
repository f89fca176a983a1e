"""Several training runs (e.g. seeds) in a process pool or on Ray, and their summary.

The train command's ``--seeds`` mode; it is part of the installed command, so it lives in
the package, not in ``scripts/``. :func:`train_runs` runs each
:class:`~planners.training.train.TrainConfig` in its own worker of the
evaluation pool or as its own Ray task (one numba thread each, Ctrl-C keeps the finished
runs, a run that fails is reported by its seed and does not stop the others). A Ray task on
another machine trains into a temporary folder there and sends the files back, so every
run's folder ends up under its ``out`` on this machine, shared file system or not.
:func:`seed_summary` evaluates each run's best model on the acceptance episodes at 8 m/s,
writes ``seeds.md`` and ``learning_curves.png`` (mean and band of the periodic evaluations)
into the study folder, and returns the table.
"""

from __future__ import annotations

import dataclasses
import socket
import tempfile
from collections.abc import Sequence
from pathlib import Path

from planners.evaluation.pool import JobResults, run_jobs
from planners.training.train import TrainConfig, TrainResult, train

SUMMARY_EPISODES = (("lap", 8.0, 0.7), ("parked", 8.0, 0.7), ("traffic", 8.0, 0.7),
                    ("friction", 8.0, 0.4))
"""(scenario, v_ref [m/s], mu) of the per-run summary, deterministic, seed 0."""


def _train_quietly(cfg: TrainConfig) -> TrainResult:
    return train(cfg, progress=False)


def _train_task(cfg: TrainConfig, host: str) -> tuple[TrainResult, dict[str, bytes] | None]:
    """A Ray task: train ``cfg``; its files too when not on ``host`` (the caller's machine).

    On ``host`` the run writes its folder in place; elsewhere it trains into a temporary
    folder and returns the files as ``{relative path: bytes}``.
    """
    if socket.gethostname() == host:
        return train(cfg, progress=False), None
    with tempfile.TemporaryDirectory(prefix="ga-drive-train-") as tmp:
        result = train(dataclasses.replace(cfg, out=tmp), progress=False)
        files = {p.relative_to(tmp).as_posix(): p.read_bytes()
                 for p in Path(tmp).rglob("*") if p.is_file()}
    return result, files


def _landed(result: TrainResult, files: dict[str, bytes] | None, out: Path) -> TrainResult:
    """``result`` with its files written under ``out`` (when they came back from a task)."""
    if files is None:
        return result
    for name, data in files.items():
        path = out / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
    return dataclasses.replace(result, out=out,
                               best_model=out / result.best_model.relative_to(result.out),
                               final_model=out / result.final_model.relative_to(result.out))


def train_runs(runs: Sequence[TrainConfig], workers: int = 1, progress: bool = True, *,
               backend: str = "pool", ray_address: str | None = None,
               resume: bool = False) -> JobResults:
    """Train each run; one at a time here, ``workers`` at a time in a pool, or on Ray.

    Args:
        runs: one config per run, each with its own ``out``.
        workers: pool processes (capped at the runs and cores), or Ray tasks at once.
        progress: a bar (of steps for a single run here, of runs otherwise).
        backend: ``"pool"`` or ``"ray"`` (:func:`planners.evaluation.pool.run_jobs`).
        ray_address: the Ray cluster (default ``RAY_ADDRESS``, else a local Ray).
        resume: continue the one run from its checkpoint, in this process.

    Returns:
        The runs' results in run order, with ``interrupted`` and ``failures``; a single run
        in this process stops at Ctrl-C with its checkpoint (its result ``interrupted``).
    """
    labels = [f"seed {cfg.seed} ({cfg.out})" for cfg in runs]
    if resume and (backend != "pool" or len(runs) != 1):
        raise ValueError(f"resume continues one run in this process, got {len(runs)} runs "
                         f"on backend {backend!r}")
    if backend == "pool" and len(runs) == 1:
        try:
            return JobResults([train(runs[0], progress=progress, resume=resume)])
        except KeyboardInterrupt:
            return JobResults([], interrupted=True)
    if backend == "pool":
        return run_jobs(_train_quietly, [(cfg,) for cfg in runs], workers, labels,
                        progress=progress)
    outs = [Path(cfg.out).absolute() for cfg in runs]
    jobs = [(dataclasses.replace(cfg, out=str(out)), socket.gethostname())
            for cfg, out in zip(runs, outs, strict=True)]
    landed: dict[int, TrainResult] = {}

    def land(index: int, returned: tuple) -> None:  # as each run finishes: Ctrl-C keeps it
        landed[index] = _landed(*returned, outs[index])

    done = run_jobs(_train_task, jobs, workers, labels, progress=progress, on_result=land,
                    backend="ray", ray_address=ray_address)
    return JobResults([landed[i] for i in done.indices], done.interrupted, done.failures,
                      done.indices)


def seed_summary(results: Sequence[TrainResult], out: Path) -> str:
    """Markdown table of every run's best model on :data:`SUMMARY_EPISODES`; writes files."""
    from planners.evaluation.episode import EpisodeSpec, run_spec
    from planners.evaluation.report import markdown_table
    from planners.training.progress import plot_seed_curves

    rows = []
    for result in results:
        name = _policy_name(result.best_model)
        for scenario, v_ref, mu in SUMMARY_EPISODES:
            episode = run_spec(EpisodeSpec(name, scenario, v_ref, mu, 0), record_plans=False)
            m = episode.metrics
            rows.append({"run": result.out.name, "scenario": scenario, "v_ref": v_ref,
                         "mu": mu, "termination": m["termination"],
                         "lap_time_s": m["lap_time_s"], "max_abs_y_m": m["max_abs_y_m"],
                         "min_clearance_m": m["min_clearance_m"],
                         "steps_per_s": result.steps_per_s,
                         "wall_time_min": result.wall_time_s / 60.0})
    columns = (("run", "run", "{}"), ("scenario", "scenario", "{}"), ("v_ref", "v_ref", "{:g}"),
               ("mu", "mu", "{:g}"), ("termination", "termination", "{}"),
               ("lap_time_s", "lap time [s]", "{:.1f}"), ("max_abs_y_m", "max|y| [m]", "{:.2f}"),
               ("min_clearance_m", "min clearance [m]", "{:.2f}"),
               ("steps_per_s", "train steps/s", "{:.0f}"),
               ("wall_time_min", "train time [min]", "{:.1f}"))
    table = markdown_table(rows, columns)
    out.mkdir(parents=True, exist_ok=True)
    (out / "seeds.md").write_text(table + "\n")
    plot_seed_curves([r.out for r in results], out / "learning_curves.png")
    return table


def _policy_name(model: Path) -> str:
    from planners.rl.model_file import read_metadata

    return f"{read_metadata(model).algorithm}:{model}"
