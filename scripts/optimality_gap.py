"""How far from optimal are GA-MPC and MPPI? Plan costs against IPOPT's (docs/optimality.md).

Examples:
    python -m scripts.optimality_gap          # 6 runs x 8 states into docs/optimality/gap
    python -m scripts.optimality_gap --sources slow --out docs/optimality/slow
    python -m scripts.optimality_gap --states-per-source 2 --out /tmp/gap --overwrite
    python -m scripts.optimality_gap --mppi-temperature 0.005 --out docs/optimality/gap_mppi0.005
    python -m scripts.optimality_gap --retable docs/optimality/gap   # tables, figure again

Needs the ``nmpc`` extra (CasADi): ``pip install -e ".[nmpc]"``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path

from planners.evaluation.optimality import (
    BUDGETS,
    SOURCE_SETS,
    GapStudyConfig,
    exceptions,
    markdown,
    read_rows,
    read_sources,
    run_study,
    summary_table,
    write_study,
    write_tables,
)


def build_parser() -> argparse.ArgumentParser:
    """The command line."""
    p = argparse.ArgumentParser(prog="optimality_gap", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=Path("docs/optimality/gap"),
                   help="output folder (default: docs/optimality/gap); must not exist")
    p.add_argument("--retable", type=Path, metavar="DIR",
                   help="run nothing: write table.md and gap.png of DIR again from its "
                        "costs.csv and states.csv")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    p.add_argument("--sources", choices=sorted(SOURCE_SETS), default="default",
                   help="closed-loop runs the states come from (default: lap, parked, "
                        "traffic, friction 0.4 under GA-MPC; slow: the 4 m/s behaviours)")
    p.add_argument("--states-per-source", type=int, default=8, help="states per run")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--ipopt-max-iter", type=int, default=500)
    p.add_argument("--mppi-temperature", type=float, default=GapStudyConfig.mppi_temperature,
                   help="lambda of the MPPI plans (default: MPPI's own, %(default)g)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.retable is not None:
        costs, states = args.retable / "costs.csv", args.retable / "states.csv"
        if not (costs.is_file() and states.is_file()):
            parser.error(f"--retable {args.retable} needs a study's costs.csv and states.csv")
        config_path = args.retable / "config.json"  # the study's budgets, if it kept them
        budgets = ([tuple(b) for b in json.loads(config_path.read_text())["budgets"]]
                   if config_path.is_file() else BUDGETS)
        files = write_tables(args.retable, read_sources(states), read_rows(costs), budgets)
        print(files[0].read_text())
        print(f"wrote {len(files)} files to {args.retable}")
        return 0
    if args.out.exists() and not args.overwrite:
        parser.error(f"--out {args.out} exists; pass --overwrite to replace it")
    try:
        config = GapStudyConfig(sources=SOURCE_SETS[args.sources],
                                states_per_source=args.states_per_source, seed=args.seed,
                                ipopt_max_iter=args.ipopt_max_iter,
                                mppi_temperature=args.mppi_temperature,
                                extra={"sources": args.sources})
    except ValueError as err:
        parser.error(str(err))
    try:
        import casadi  # noqa: F401
    except ImportError:
        print("optimality_gap: error: needs CasADi, pip install -e '.[nmpc]'", file=sys.stderr)
        return 2
    states, rows, info = run_study(config, progress=not args.quiet)
    if args.out.exists():
        shutil.rmtree(args.out)
    files = write_study(args.out, config, states, rows, info)
    print(markdown(summary_table(rows, config.budgets)))
    bad = exceptions(rows)
    print(f"\nIPOPT worse than the paper-budget GA-MPC on {len(bad)} of {len(states)} states")
    print(f"wrote {len(files)} files to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
