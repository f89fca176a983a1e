"""Training studies: several runs (e.g. seeds) in a process pool, and their summary.

:func:`train_runs` runs each :class:`~planners.rl.train.TrainConfig` in its own worker of the
evaluation pool (one numba thread each, Ctrl-C keeps the finished runs). :func:`seed_summary`
evaluates each run's best model on the acceptance episodes at 8 m/s, writes ``seeds.md``
and ``learning_curves.png`` (mean and band of the periodic evaluations) into the study
folder, and returns the table.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from planners.evaluation.pool import JobResults, run_jobs
from planners.rl.train import TrainConfig, TrainResult, train

SUMMARY_EPISODES = (("lap", 8.0, 0.7), ("parked", 8.0, 0.7), ("traffic", 8.0, 0.7),
                    ("friction", 8.0, 0.4))
"""(scenario, v_ref [m/s], mu) of the per-run summary, deterministic, seed 0."""


def _train_quietly(cfg: TrainConfig) -> TrainResult:
    return train(cfg, progress=False)


def train_runs(runs: Sequence[TrainConfig], workers: int = 1,
               progress: bool = True) -> JobResults:
    """Train each run; one at a time in this process, or ``workers`` at a time in a pool."""
    if len(runs) == 1:
        try:
            return JobResults([train(runs[0], progress=progress)])
        except KeyboardInterrupt:
            return JobResults([], interrupted=True)
    return run_jobs(_train_quietly, [(cfg,) for cfg in runs], workers,
                    [f"seed {cfg.seed}" for cfg in runs], progress=progress)


def seed_summary(results: Sequence[TrainResult], out: Path) -> str:
    """Markdown table of every run's best model on :data:`SUMMARY_EPISODES`; writes files."""
    from planners.evaluation.episode import EpisodeSpec, run_spec
    from planners.evaluation.report import markdown_table
    from planners.rl.progress import plot_seed_curves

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
