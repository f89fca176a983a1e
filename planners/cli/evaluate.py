"""Run policies on the paper's scenarios and write metrics, tables and figures.

Examples:
    ga-drive-evaluate                                  # GA-MPC, lap at 8 m/s
    ga-drive-evaluate --policy ga-mpc mppi pure-pursuit --scenario all --workers 2
    ga-drive-evaluate --scenario friction --mu 0.3 0.7 --video
    ga-drive-evaluate --policy ga-mpc ga-mpc:n_pop=100,n_gen=20 --scenario parked
    ga-drive-evaluate --env highway:racetrack-v0 --policy ga-mpc mppi pure-pursuit --seeds 0 1
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from ga_drive_env.highway.bridge import ELLIPSE_FITS, MAPPINGS, BridgeConfig
from ga_drive_env.scenarios import SCENARIO_NAMES
from ga_drive_env.tracks.track import load_track
from planners.evaluation.episode import EvalConfig, evaluate, record_frames
from planners.evaluation.highway import (
    HighwayEvalConfig,
    evaluate_highway,
    highway_env_id,
    policy_table,
    write_highway_report,
)
from planners.evaluation.plots import write_figures
from planners.evaluation.report import (
    markdown_table,
    write_config,
    write_gif,
    write_metrics,
    write_summary,
)
from planners.registry import policy_names, validate_policy_name

URBAN = "urban"
URBAN_ONLY = ("scenario", "mu", "video")
"""Options that only apply to ``--env urban``."""
DEFAULT_SCENARIO = "lap"
DEFAULT_V_REF = 8.0


def build_parser() -> argparse.ArgumentParser:
    """The command line."""
    p = argparse.ArgumentParser(prog="ga-drive-evaluate", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default=URBAN,
                   help="urban (GaDrive/UrbanLap-v0, default) or highway:<highway-env id>, "
                        "e.g. highway:racetrack-v0 (its road as our Track, its traffic)")
    p.add_argument("--mapping", choices=MAPPINGS, default=MAPPINGS[0],
                   help="highway: how our inputs drive highway-env's car (default: emulate)")
    p.add_argument("--ellipse", choices=ELLIPSE_FITS, default=ELLIPSE_FITS[0],
                   help="highway: ellipse standing for each 5 m x 2 m car (default: "
                        "circumscribed)")
    p.add_argument("--policy", nargs="+", default=["ga-mpc"],
                   help=f"policies: {', '.join(policy_names())} (default: ga-mpc); a "
                        "planner takes its config's fields as NAME:field=value,..., e.g. "
                        "ga-mpc:n_pop=100,n_gen=20 (values: int, float, true/false, text)")
    p.add_argument("--scenario", nargs="+", choices=[*SCENARIO_NAMES, "all"],
                   help="scenarios (default: lap at 8 m/s; 'all' for the four)")
    p.add_argument("--v-ref", nargs="+", type=float,
                   help="reference speeds [m/s] (default: each scenario's paper values)")
    p.add_argument("--mu", nargs="+", type=float,
                   help="plant frictions (default: each scenario's paper values)")
    p.add_argument("--track", default="urban_lap", help="urban_lap or a CSV of x,y [m]")
    p.add_argument("--seeds", nargs="+", type=int, default=[0])
    p.add_argument("--time-limit", type=float,
                   help="episode time limit [s] (default: the env's; racetrack-v0: 300 s)")
    p.add_argument("--workers", type=int, default=1, help="processes for the sweep")
    p.add_argument("--out", type=Path, default=Path("results"), help="parent output folder")
    p.add_argument("--run-name", help="folder under --out (default: scenario_policy_seed_time)")
    p.add_argument("--video", action="store_true", help="also write a GIF of the first episode")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def config_from_args(args: argparse.Namespace) -> EvalConfig:
    """Turn parsed arguments into an EvalConfig (ValueError on invalid combinations)."""
    for name in args.policy:
        validate_policy_name(name)
    if args.scenario is None:
        scenarios = (DEFAULT_SCENARIO,)
        v_refs = tuple(args.v_ref) if args.v_ref else (DEFAULT_V_REF,)
    else:
        scenarios = SCENARIO_NAMES if "all" in args.scenario else tuple(args.scenario)
        v_refs = tuple(args.v_ref) if args.v_ref else None
    load_track(args.track)
    return EvalConfig(policies=tuple(args.policy), scenarios=scenarios, v_refs=v_refs,
                      mus=tuple(args.mu) if args.mu else None, seeds=tuple(args.seeds),
                      track=args.track, time_limit=args.time_limit, workers=args.workers)


def highway_config_from_args(args: argparse.Namespace) -> HighwayEvalConfig:
    """Parsed arguments of a ``--env highway:...`` run as a HighwayEvalConfig (ValueError)."""
    env_id = highway_env_id(args.env)
    given = [f"--{name.replace('_', '-')}" for name in URBAN_ONLY if getattr(args, name)]
    if args.track != "urban_lap":
        given.append("--track")
    if given:
        raise ValueError(f"{', '.join(given)} only apply to --env {URBAN}")
    if args.v_ref and len(args.v_ref) > 1:
        raise ValueError("--env highway:... takes one --v-ref")
    bridge = BridgeConfig(env_id=env_id, duration=args.time_limit, mapping=args.mapping,
                          ellipse=args.ellipse, **({"v_ref": args.v_ref[0]} if args.v_ref else {}))
    return HighwayEvalConfig(policies=tuple(args.policy), seeds=tuple(args.seeds), bridge=bridge,
                             workers=args.workers, record_plans=not args.no_figures)


def prepare_out(out: Path, run_name: str) -> Path:
    """Create and probe the run folder; OSError if it cannot be written."""
    run_dir = out / run_name
    run_dir.mkdir(parents=True, exist_ok=True)
    probe = run_dir / ".write_test"
    probe.write_text("")
    probe.unlink()
    return run_dir


def run_name(args: argparse.Namespace, scenarios: Sequence[str],
             policies: Sequence[str], seeds: Sequence[int]) -> str:
    """``--run-name``, or scenario_policy_seed_timestamp, safe as a folder name."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    name = args.run_name or (f"{'+'.join(scenarios)}_{'+'.join(policies)}"
                             f"_seed{'+'.join(map(str, seeds))}_{stamp}")
    return name.replace(":", "-").replace("/", "-")


def _open_run_dir(args: argparse.Namespace, name: str) -> Path | None:
    try:
        return prepare_out(args.out, name)
    except OSError as err:
        print(f"ga-drive-evaluate: error: cannot write to --out {args.out}: {err.strerror}",
              file=sys.stderr)
        return None


def main_highway(args: argparse.Namespace, config: HighwayEvalConfig) -> int:
    """The ``--env highway:...`` run: episodes over seeds, metrics, summary and top views."""
    name = run_name(args, (config.bridge.env_id,), config.policies, config.seeds)
    run_dir = _open_run_dir(args, name)
    if run_dir is None:
        return 2
    results = evaluate_highway(config, progress=not args.quiet)
    write_config(config, run_dir)
    files = write_metrics(results, run_dir)
    files += write_highway_report(results, config.bridge, run_dir,
                                  f"ga-drive on highway-env {config.bridge.env_id}: {name}",
                                  figures=not args.no_figures)
    print(policy_table(results))
    print(f"\nwrote {len(files)} files to {run_dir}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.env != URBAN:
        try:
            highway = highway_config_from_args(args)
        except ValueError as err:
            parser.error(str(err))
        return main_highway(args, highway)
    if args.mapping != MAPPINGS[0] or args.ellipse != ELLIPSE_FITS[0]:
        parser.error("--mapping and --ellipse only apply to --env highway:<id>")
    try:
        config = config_from_args(args)
    except ValueError as err:
        parser.error(str(err))
    name = run_name(args, config.scenarios, config.policies, config.seeds)
    run_dir = _open_run_dir(args, name)
    if run_dir is None:
        return 2
    results = evaluate(config, progress=not args.quiet)
    write_config(config, run_dir)
    files = write_metrics(results, run_dir)
    files.append(write_summary(results, run_dir, f"ga-drive evaluation {name}"))
    track = load_track(config.track)
    if not args.no_figures:
        files += write_figures(results, track, run_dir)
    if args.video:
        _, frames = record_frames(config.episodes()[0])
        files.append(write_gif(frames, run_dir / "episode.gif", fps=10))
    print(markdown_table([r.metrics for r in results]))
    print(f"\nwrote {len(files)} files to {run_dir}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
