"""Produce docs/benchmark.md, its figures and the README's benchmark block.

    python -m scripts.make_benchmark --workers 2             # every policy, urban-test and paper
    python -m scripts.make_benchmark --add --policy nmpc --episodes 10 --suite urban-test
    python -m scripts.make_benchmark --rebuild               # the documents again, no episode

Runs the first ``--episodes`` episodes of ``urban-test`` (held-out procedural roads with
random traffic, default 100) and the whole ``paper`` suite for every policy (GA-MPC, MPPI,
pure pursuit, the adaptive planners and the shipped PPO policy when the rl extra is
installed), and writes the outcome rates with their 95 % intervals, the paired comparison
against GA-MPC, the failure categories and top views of representative failures. Rows go
to docs/benchmark/metrics.csv and metrics.json, the commands and the machine to run.json.
``--add`` runs only ``--policy`` (on ``--suite``) and puts its rows in place of the same
episodes' rows; ``--rebuild`` writes the documents again from docs/benchmark/ (with
``--figures``, after drawing the representative failures again). The suites run without
recording plans; the drawn failures run again with them (and must end as their rows say).

Options are checked before the first episode (exit 2). A run stopped by Ctrl-C (exit 130) or
with failed episodes (listed, exit 1) writes no documents.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

from ga_drive_env.suites import get_suite
from planners.errors import ConfigError
from planners.evaluation.episode import (
    EpisodeSpec,
    EvalConfig,
    episode_label,
    evaluate_for_documents,
    run_spec,
)
from planners.evaluation.metrics import SUITE_METRICS
from planners.evaluation.plots import write_failure_views
from planners.evaluation.pool import BACKENDS
from planners.evaluation.provenance import (
    produced_by,
    record_run,
    run_entry,
)
from planners.evaluation.report import (
    merge_rows,
    metric_rows,
    portable,
    read_metrics,
    replace_block,
    study_record,
    write_document,
    write_metric_rows,
)
from planners.evaluation.suite_report import (
    category_table,
    failure_category,
    failure_table,
    front_table,
    outcome,
    paired_table,
    rate_table,
)
from planners.extras import missing_modules

README_START = "<!-- benchmark:start -->"
README_END = "<!-- benchmark:end -->"
SUITES = ("urban-test", "paper")
"""The suites of the benchmark document, in its order."""
REFERENCE = "ga-mpc"
"""The policy every other is compared with on the same episodes."""
PLANNERS = ("ga-mpc", "mppi", "pure-pursuit", "ga-mpc-adaptive", "mppi-adaptive")
"""The compared planners (PPO joins when the rl extra and its model are here)."""
FIGURES_PER_POLICY = 2
"""Representative failures drawn per policy: the first of its most frequent categories."""


def available_policies() -> tuple[str, ...]:
    """The planners, and the shipped PPO policy when SB3 and its model are installed."""
    if missing_modules(("stable_baselines3",)):
        return PLANNERS
    from planners.rl.policy import shipped_model_path

    return (*PLANNERS, "ppo") if shipped_model_path().exists() else PLANNERS


def suite_configs(args: argparse.Namespace) -> list[EvalConfig]:
    """One EvalConfig per suite to run, every option checked (ConfigError naming it)."""
    if args.backend != "ray" and args.ray_address:
        raise ValueError("--ray-address only applies to --backend ray")
    policies = tuple(args.policy) if args.policy else available_policies()
    configs = []
    for suite in args.suite or SUITES:
        n = args.episodes if get_suite(suite).kind == "procedural" else None
        configs.append(EvalConfig(policies=policies, suite=suite, n_episodes=n,
                                  workers=args.workers, record_plans=False))
    return configs


def representative_failures(rows: Sequence[dict]) -> list[dict]:
    """Per policy, the row of the first failure of each of its most frequent categories."""
    chosen = []
    by_policy: dict[str, dict[str, list[dict]]] = {}
    for r in rows:
        if outcome(r) != "success":
            by_policy.setdefault(r["policy"], {}).setdefault(failure_category(r), []).append(r)
    for categories in by_policy.values():
        ranked = sorted(categories.values(), key=len, reverse=True)
        chosen += [group[0] for group in ranked[:FIGURES_PER_POLICY]]
    return chosen


def draw_failures(rows: Sequence[dict], policies: Sequence[str], figures: Path) -> None:
    """Top views of the representative failures of ``policies``, their old ones removed.

    The suites run without recording plans (memory); the drawn episodes run again with them,
    and must end as their rows say (episodes are seeded).

    Raises:
        RuntimeError: an episode ran again ended otherwise than its row.
    """
    for policy in policies:
        for old in figures.glob(f"failure_*_{portable(policy)}.png"):
            old.unlink()
    again = []
    for row in representative_failures([r for r in rows if r["policy"] in policies]):
        episode = get_suite(row["suite"]).episode(int(row["episode"]))
        result = run_spec(EpisodeSpec.of_suite(row["policy"], episode))
        if outcome(result.metrics) != outcome(row):
            raise RuntimeError(f"{episode_label(result.spec)} ran again ended "
                               f"{outcome(result.metrics)}, its row says {outcome(row)}")
        again.append(result)
    write_failure_views(again, figures, limit=len(again))


def run_suites(args: argparse.Namespace, configs: Sequence[EvalConfig]
               ) -> tuple[list[dict], dict[str, float]] | int:
    """Run the suites.

    Returns the rows and each suite's wall time [s], or the exit code: 130 interrupted, 1
    failed episodes, 2 Ray could not run them.
    """
    rows: list[dict] = []
    walls: dict[str, float] = {}
    for config in configs:
        start = time.perf_counter()
        results = evaluate_for_documents(config, "make_benchmark", backend=args.backend,
                                         ray_address=args.ray_address, threads=args.threads)
        if isinstance(results, int):
            return results
        walls[config.suite] = time.perf_counter() - start
        print(f"{config.suite}: {len(results)} episodes in {walls[config.suite]:.0f} s",
              file=sys.stderr)
        rows += metric_rows(results)
    return rows, walls


def coverage(rows: Sequence[dict]) -> str:
    """How many episodes each policy drove per suite: the common count, and the exceptions."""
    counts = Counter((r["suite"], r["policy"]) for r in rows)
    policies = list(dict.fromkeys(r["policy"] for r in rows))
    parts, exceptions = [], False
    for suite in dict.fromkeys(r["suite"] for r in rows):
        common = Counter(counts[suite, p] for p in policies if counts[suite, p]).most_common(1)
        n = common[0][0]
        others = [f"{p}: {counts[suite, p] or 'not run'}" for p in policies
                  if counts[suite, p] != n]
        exceptions = exceptions or bool(others)
        parts.append(f"`{suite}` {n} episodes per policy"
                     + (f" ({', '.join(others)})" if others else ""))
    note = " A slower solver runs fewer episodes, and its interval is wider." if exceptions else ""
    return "; ".join(parts) + "." + note


def benchmark_markdown(rows: Sequence[dict], produced: str, figures: Sequence[Path],
                       docs: Path) -> str:
    """docs/benchmark.md: the suites, the summary, outcomes, pairs, failures and figures."""
    suites_text = "\n".join(f"- `{name}` (version {get_suite(name).version}): "
                            f"{get_suite(name).description}" for name in SUITES)
    pictures = "\n\n".join(f"![{p.stem}]({p.relative_to(docs).as_posix()})" for p in figures)
    return "\n\n".join([
        "# Benchmark",
        f"Produced by {produced}. Every number below comes from those runs "
        "(docs/benchmark/metrics.csv); re-run them to reproduce it: every episode is seeded.",
        "## Suites",
        suites_text,
        "Procedural roads and random scenarios are described in docs/design.md §2.6 and "
        "§6.1-6.2; the held-out roads and scenario seeds of `urban-test` are never used in "
        "training. An episode is a **success** when it completes its route (250 m on "
        "`urban-test`, the lap on `paper`) without collision and with the CoG never beyond the "
        "planner's lateral bound; a completed route beyond the bound is *out of bounds*.",
        "## Summary",
        coverage(rows),
        front_table(rows),
        "## Outcomes",
        "Rates with 95 % Wilson intervals; cost and speed over completed routes, means with "
        "95 % BCa bootstrap intervals.",
        rate_table(rows),
        f"## Paired comparison against {REFERENCE}",
        "Each policy minus GA-MPC on the episodes both ran (same road, traffic and seed): "
        "success difference with Newcombe's paired interval and the exact McNemar p-value; "
        "cost and speed differences over the episodes both completed.",
        paired_table(rows, REFERENCE) if any(r["policy"] == REFERENCE for r in rows) else
        f"({REFERENCE} was not run.)",
        "## Failure categories",
        "A failure on an episode another policy passed is the failing policy's (the layout is "
        "passable); one no other policy passed is the first to look at for a layout that the "
        "feasibility rule let through but no driver could pass.",
        category_table(rows),
        "## Representative failures",
        "The first failure of each policy's most frequent categories, on its own road: the "
        "path driven, planned horizons and the obstacles.",
        pictures or "No failures.",
        "## Every failure",
        failure_table(rows),
    ]) + "\n"


def readme_block(rows: Sequence[dict], produced: str) -> str:
    """The README's benchmark block: one line per policy, success per suite, median cost."""
    return "\n\n".join([
        README_START,
        "Success (route completed, no collision, never beyond the planner's bound) with its "
        "95 % interval on the held-out `urban-test` roads and traffic and on the paper's "
        "scenarios, and the median closed-loop cost of completed routes; the outcomes, the "
        "paired comparison, the failures and their figures are in "
        "[docs/benchmark.md](docs/benchmark.md).",
        front_table(rows),
        coverage(rows),
        f"Made by {produced}.",
        README_END,
    ])


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    p = argparse.ArgumentParser(prog="make_benchmark", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--workers", type=int, default=2,
                   help="pool processes (capped at min(episodes, cores)), or Ray tasks at once")
    p.add_argument("--backend", choices=BACKENDS, default="pool")
    p.add_argument("--ray-address", help="ray: the cluster's HEAD:PORT")
    p.add_argument("--threads", type=int, help="numba threads per episode (default 1)")
    p.add_argument("--episodes", type=int, default=100,
                   help="episodes of urban-test (the paper suite runs whole)")
    p.add_argument("--policy", nargs="+", help="default: every available policy")
    p.add_argument("--suite", nargs="+", choices=SUITES, help="default: all of them")
    p.add_argument("--docs", type=Path, default=Path("docs"))
    p.add_argument("--readme", type=Path, default=Path("README.md"))
    p.add_argument("--rebuild", action="store_true",
                   help="only rewrite benchmark.md and the README block from docs/benchmark/")
    p.add_argument("--figures", action="store_true",
                   help="with --rebuild: draw the representative failures again (runs those "
                        "episodes only)")
    p.add_argument("--add", action="store_true",
                   help="run only --policy and merge its rows into docs/benchmark/")
    args = p.parse_args(argv)
    if args.figures and not args.rebuild:
        p.error("--figures only applies to --rebuild (a run draws its failures anyway)")
    data_dir = args.docs / "benchmark"
    try:
        run_path, run, rows = study_record(data_dir, args.rebuild, args.add, args.policy)
    except ValueError as err:
        p.error(str(err))
    if args.rebuild:
        if args.figures:
            draw_failures(rows, list(dict.fromkeys(r["policy"] for r in rows)),
                          data_dir / "figures")
    else:
        try:
            configs = suite_configs(args)
        except (ConfigError, ValueError) as err:
            p.error(str(err))
        entry = run_entry("scripts.make_benchmark", argv)
        try:
            ran = run_suites(args, configs)
        except KeyboardInterrupt:
            print("interrupted", file=sys.stderr)
            return 130
        if isinstance(ran, int):
            return ran
        rows, walls = ran
        entry["wall_s"] = {suite: round(wall, 1) for suite, wall in walls.items()}
        entry["policies"] = list(configs[0].policies)
        if args.add:
            rows = merge_rows(json.loads((data_dir / "metrics.json").read_text()), rows)
        write_metric_rows(rows, data_dir, SUITE_METRICS)
        run = record_run(run_path, entry, args.add)
        rows = read_metrics(data_dir / "metrics.json")
        draw_failures(rows, configs[0].policies, data_dir / "figures")
    order = {name: i for i, name in enumerate(SUITES)}
    rows = sorted(rows, key=lambda r: order[r["suite"]])  # stable: policies keep their order
    figures = sorted((data_dir / "figures").glob("failure_*.png"))
    write_document(args.docs / "benchmark.md",
                   benchmark_markdown(rows, produced_by(run), figures, args.docs))
    block = readme_block(rows, produced_by(run, machine=False))
    args.readme.write_text(replace_block(args.readme.read_text(), README_START, README_END,
                                         block))
    print(f"wrote {args.docs / 'benchmark.md'} and the README's benchmark block")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
