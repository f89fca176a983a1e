"""Produce docs/results.md, its figures and the README's results block.

    python -m scripts.make_results --workers 2
    python -m scripts.make_results --backend ray --ray-address HEAD:6379   # on a Ray cluster
    python -m scripts.make_results --rebuild    # the documents again, from docs/results/
    python -m scripts.make_results --add --policy nmpc --scenario lap parked traffic

Runs every scenario of ``ga_drive_env.SCENARIO_NAMES`` (the paper's experiments and ours, at
the speeds and frictions of their data) for ga-mpc, mppi and pure-pursuit, and for the
shipped PPO policy when the rl extra is installed; hand-written discussion comes from
docs/discussion.md, the highway-env section from docs/highway/results.md. ``--rebuild`` runs
nothing: it writes results.md and the README block again from the last run's metrics.json
and run.json (after editing the discussion), with that run's command and machine. ``--add``
runs only the given policies (on ``--scenario`` and ``--v-ref``, default all at the paper's
speeds), puts their rows in place of the same episodes' rows of the last run (or after them)
and writes the documents, which then name both commands: for a policy too slow to run on
everything (``nmpc``).

Options are checked before the first episode (exit 2). A run stopped by Ctrl-C (exit 130)
or with failed episodes (listed by configuration, exit 1) writes no documents.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

from ga_drive_env.scenarios import SCENARIO_NAMES
from ga_drive_env.tracks.track import Track
from planners.evaluation.episode import EvalConfig, evaluate_for_documents
from planners.evaluation.plots import write_figures
from planners.evaluation.pool import BACKENDS
from planners.evaluation.provenance import (
    produced_by,
    record_run,
    run_entry,
)
from planners.evaluation.report import (
    comparison_table,
    markdown_table,
    merge_rows,
    metric_rows,
    read_metrics,
    replace_block,
    study_record,
    success_table,
    write_document,
    write_metric_rows,
    write_summary,
)
from planners.extras import missing_modules

README_START = "<!-- results:start -->"
README_END = "<!-- results:end -->"


def results_markdown(metrics: Sequence[dict], produced_by: str, figures: dict[str, str],
                     discussion: str, extra_sections: Sequence[str] = ()) -> str:
    """docs/results.md: the command, the comparison with the paper, every episode, figures.

    Args:
        metrics: the metric rows of every episode of the run.
        produced_by: Markdown naming the exact commands that produced the run and where and
            when they ran (:func:`planners.evaluation.provenance.machine_line`).
        figures: caption -> path relative to the document.
        discussion: hand-written Markdown on what the numbers mean (included verbatim).
        extra_sections: further Markdown sections (e.g. the highway-env results).
    """
    parts = [
        "# Results",
        f"Produced by {produced_by}. Every number and figure below comes "
        "from that run; re-run it to reproduce them (episodes are seeded).",
        "## The paper's experiments, policy by policy",
        "Each cell: how the episode ended, the largest |y| [m], time spent beyond the "
        "planner's 1.75 m bound and the smallest accurate clearance to an obstacle [m].",
        comparison_table(metrics),
        "## Every episode",
        "Columns are documented in the README; `cost` is the closed-loop paper cost "
        "(sum of stage costs times dt, GA-MPC's weights for every policy).",
        markdown_table(metrics),
        "## Figures",
        *(f"### {caption}\n\n![{caption}]({path})" for caption, path in figures.items()),
        "## Discussion",
        discussion.strip(),
        *extra_sections,
    ]
    return "\n\n".join(parts) + "\n"


def readme_block(metrics: Sequence[dict], produced_by: str) -> str:
    """The README's results block: the clean laps of each policy per scenario (one screen)."""
    return "\n\n".join([
        README_START,
        "Clean laps (completed, no contact, never beyond the 1.75 m bound) among each "
        "scenario's episodes at the paper's speeds and frictions, three seeds each; the "
        "paper's outcomes, every episode, the figures and the discussion are in "
        "[docs/results.md](docs/results.md).",
        success_table(metrics),
        f"Made by {produced_by}.",
        README_END,
    ])


def available_policies() -> tuple[str, ...]:
    """The compared policies; the shipped PPO policy only when SB3 and the model are here."""
    names = ["ga-mpc", "mppi", "pure-pursuit"]
    try:
        import stable_baselines3  # noqa: F401

        from planners.rl.policy import shipped_model_path

        if shipped_model_path().exists():
            names.append("ppo")
    except ImportError:
        pass
    return tuple(names)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    p = argparse.ArgumentParser(prog="make_results", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--workers", type=int, default=2,
                   help="pool processes (capped at min(episodes, cores)), or Ray tasks at once")
    p.add_argument("--backend", choices=BACKENDS, default="pool",
                   help="pool (default) or ray: every episode a Ray task (docs/ray.md)")
    p.add_argument("--ray-address",
                   help="ray: the cluster's HEAD:PORT (default: RAY_ADDRESS, else a local Ray)")
    p.add_argument("--threads", type=int, help="numba threads per episode (default 1)")
    p.add_argument("--seeds", nargs="+", type=int, default=[0])
    p.add_argument("--policy", nargs="+", help="default: every available policy")
    p.add_argument("--docs", type=Path, default=Path("docs"))
    p.add_argument("--readme", type=Path, default=Path("README.md"))
    p.add_argument("--rebuild", action="store_true",
                   help="only rewrite results.md and the README block from docs/results/")
    p.add_argument("--add", action="store_true",
                   help="run only --policy and merge its rows into the last run's "
                        "docs/results/ (rows of the same episodes replaced)")
    p.add_argument("--scenario", nargs="+", choices=SCENARIO_NAMES,
                   help="with --add: the scenarios (default: all)")
    p.add_argument("--v-ref", nargs="+", type=float,
                   help="with --add: reference speeds [m/s] (default: the paper's)")
    args = p.parse_args(argv)
    if not args.add and (args.scenario or args.v_ref):
        p.error("--scenario and --v-ref only apply to --add")
    data_dir = args.docs / "results"
    try:
        run_path, run, metrics = study_record(data_dir, args.rebuild, args.add, args.policy)
    except ValueError as err:
        p.error(str(err))
    if not args.rebuild:
        try:
            config = sweep_config(args)
        except ValueError as err:
            p.error(str(err))
        entry = run_entry("scripts.make_results", argv)
        try:
            metrics = run_and_plot(args, config)
        except KeyboardInterrupt:  # outside the sweep (Ray start-up, figures)
            print("interrupted", file=sys.stderr)
            return 130
        if isinstance(metrics, int):
            return metrics
        run = record_run(run_path, {**entry, "policies": list(config.policies)}, args.add)
    policies = list(dict.fromkeys(m["policy"] for m in metrics))
    base = "figures/ga-mpc"
    figures = {
        "GA-MPC, full lap at 8 m/s (paper fig:res_7)": f"{base}/top_lap_ga-mpc_v8_mu0.7_seed0.png",
        "GA-MPC, y, V_x, delta, tau along the lap at 4 and 8 m/s (fig:res_8)":
            f"{base}/signals_lap.png",
        "GA-MPC, friction sweep at turns 1 and 2 (fig:res_10t)": f"{base}/friction_turns.png",
        "GA-MPC, parked car at 4, 8, 12, 18 m/s (fig:res_12)": f"{base}/parked_speeds.png",
        "GA-MPC, traffic frames (fig:res_13)": f"{base}/traffic_frames_ga-mpc_seed0.png",
        "GA-MPC, compute time per step (fig:res_14)": f"{base}/compute_time.png",
        **{f"{p}, traffic frames": f"figures/{p}/traffic_frames_{p}_seed0.png"
           for p in policies if p != "ga-mpc"},
    }
    discussion_path = args.docs / "discussion.md"
    discussion = discussion_path.read_text() if discussion_path.exists() else ""
    highway = args.docs / "highway" / "results.md"
    # its links are relative to docs/highway/, its headings one level below this document's
    extra = ([re.sub(r"^#", "##", highway.read_text().replace("](", "](highway/"), flags=re.M)]
             if highway.exists() else [])
    write_document(args.docs / "results.md",
                   results_markdown(metrics, produced_by(run), figures, discussion, extra))
    block = readme_block(metrics, produced_by(run, machine=False))
    args.readme.write_text(replace_block(args.readme.read_text(), README_START, README_END,
                                         block))
    print(f"wrote {args.docs / 'results.md'} and the README's results block")
    return 0


def sweep_config(args: argparse.Namespace) -> EvalConfig:
    """The experiments' EvalConfig, every option checked (ValueError naming it)."""
    if args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    if args.threads is not None and args.threads < 1:
        raise ValueError(f"--threads must be >= 1, got {args.threads}")
    if args.backend != "ray" and args.ray_address:
        raise ValueError("--ray-address only applies to --backend ray")
    if args.backend == "ray" and missing_modules(("ray",)):
        from planners.evaluation.ray_backend import INSTALL_HINT

        raise ValueError(INSTALL_HINT)
    policies = tuple(args.policy) if args.policy else available_policies()
    config = EvalConfig(policies=policies, scenarios=tuple(args.scenario or SCENARIO_NAMES),
                        v_refs=tuple(args.v_ref) if args.v_ref else None,
                        seeds=tuple(args.seeds), workers=args.workers)
    return config


def run_and_plot(args: argparse.Namespace, config: EvalConfig | None = None
                 ) -> list[dict] | int:
    """Run the experiments, write metrics, summary and figures; the episodes' metric rows.

    Returns the exit code instead when interrupted (130), when episodes failed (1) or Ray
    could not run them (2); nothing is written then.
    """
    config = config or sweep_config(args)
    results = evaluate_for_documents(config, "make_results", backend=args.backend,
                                     ray_address=args.ray_address, threads=args.threads)
    if isinstance(results, int):
        return results
    data_dir = args.docs / "results"
    rows = metric_rows(results)
    if args.add:
        rows = merge_rows(json.loads((data_dir / "metrics.json").read_text()), rows)
    write_metric_rows(rows, data_dir)
    metrics = read_metrics(data_dir / "metrics.json")
    write_summary(metrics, data_dir, "ga-drive results")
    track = Track.urban_lap()
    rows_of = Counter(row["policy"] for row in rows)
    for policy in config.policies:
        own = [r for r in results if r.spec.policy == policy]
        folder = args.docs / "figures" / policy.replace(":", "-")
        # the compute-time figure spans all of a policy's episodes: not from a partial --add
        write_figures(own, track, folder, top_views=policy == "ga-mpc",
                      compute_times=len(own) == rows_of[policy])
    return metrics


if __name__ == "__main__":
    raise SystemExit(main())
