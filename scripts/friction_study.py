"""The adaptive planners against their plain twins on slippery roads (docs/adaptive.md §3).

Runs each planner and its ``-adaptive`` twin on the friction scenario at every plant mu and
on two patch layouts (the ``wet_patch`` scenario; mu 0.2 from inside turn 2), then writes
``table.md`` (end, lap, max |y| and the estimate's settle time per seed), ``settle.csv`` and
the figures ``settling.png`` (the estimate entering turn 1 on the friction sweep) and
``signals_<case>.png`` (seed 0 along the lap, estimate panel against the plant's friction).

Examples:
    python -m scripts.friction_study --workers 2            # into docs/adaptive
    python -m scripts.friction_study --planners ga-mpc --mus 0.3 0.7 --seeds 0 --out /tmp/fs
"""

from __future__ import annotations

import argparse
import json
import shlex
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path

from ga_drive_env.tracks.track import Track
from planners.evaluation.friction_study import (
    FrictionStudyConfig,
    run_study,
    settling_figure,
    write_study,
)
from planners.evaluation.plots import signals_vs_s
from planners.evaluation.results_doc import machine_line


def build_parser() -> argparse.ArgumentParser:
    """The command line."""
    d = FrictionStudyConfig()
    p = argparse.ArgumentParser(prog="friction_study", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=Path("docs/adaptive"),
                   help="output folder (default: docs/adaptive); must not exist")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    p.add_argument("--planners", nargs="+", default=list(d.planners),
                   help="ga-mpc and/or mppi, with options (ga-mpc:n_pop=100); each runs "
                        "beside its -adaptive twin with the same options")
    p.add_argument("--mus", nargs="+", type=float, default=list(d.mus),
                   help="plant frictions of the friction scenario")
    p.add_argument("--seeds", nargs="+", type=int, default=list(d.seeds))
    p.add_argument("--time-limit", type=float, help="episode time limit [s]")
    p.add_argument("--workers", type=int, default=1, help="processes per sweep")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.out.exists() and not args.overwrite:
        parser.error(f"--out {args.out} exists; pass --overwrite to replace it")
    command = "python -m scripts.friction_study " + shlex.join(
        sys.argv[1:] if argv is None else list(argv))
    try:
        config = FrictionStudyConfig(planners=tuple(args.planners), mus=tuple(args.mus),
                                     seeds=tuple(args.seeds), time_limit=args.time_limit,
                                     workers=args.workers,
                                     extra={"command": command, "machine": machine_line()})
        config.sweeps()  # each EvalConfig checks what an episode would reject
    except (TypeError, ValueError) as err:
        parser.error(str(err))
    try:
        cases, episodes = run_study(config, progress=not args.quiet)
    except KeyboardInterrupt:
        print("interrupted: nothing written", file=sys.stderr)
        return 130
    except RuntimeError as err:  # failed episodes, listed by configuration
        print(f"friction_study: {err}; nothing written", file=sys.stderr)
        return 1
    track = Track.urban_lap()
    figures = {"settling": settling_figure(episodes["friction"])}
    for case in config.patch_cases:
        first = [r for r in episodes[case.name] if r.spec.seed == config.seeds[0]]
        figures[f"signals_{case.name}"] = signals_vs_s(first, track, title=case.label)
    if args.out.exists():
        shutil.rmtree(args.out)
    files = write_study(args.out, cases, config.labels(), figures)
    config_path = args.out / "config.json"
    config_path.write_text(json.dumps({
        "planners": config.planners, "mus": config.mus, "seeds": config.seeds,
        "v_ref": config.v_ref, "time_limit": config.time_limit,
        "patch_cases": [{"label": c.label, "patches": None if c.patches is None else
                         [[p.s_start, p.s_end, p.mu] for p in c.patches]}
                        for c in config.patch_cases], **config.extra}, indent=2))
    print((args.out / "table.md").read_text())
    print(f"wrote {len(files) + 1} files to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
