"""Run policies on the paper's scenarios and write metrics, tables and figures.

Examples:
    ga-drive-evaluate                                  # GA-MPC, lap at 8 m/s
    ga-drive-evaluate --policy ga-mpc mppi pure-pursuit --scenario all --workers 2
    ga-drive-evaluate --scenario friction --mu 0.3 0.7 --video
    ga-drive-evaluate --policy ga-mpc ga-mpc:n_pop=100,n_gen=20 --scenario parked
    ga-drive-evaluate --env highway:racetrack-v1 --policy ga-mpc mppi pure-pursuit --seeds 0 1
    ga-drive-evaluate --scenario all --seeds 0 1 2 --backend ray    # local Ray, all cores
    ga-drive-evaluate --scenario all --backend ray --ray-address HEAD:6379   # a cluster
    ga-drive-evaluate --policy ga-mpc ppo --suite urban-test --episodes 100 --workers 2

Every option is checked before the first episode (exit 2, nothing written). Rows are
appended to metrics.csv as episodes finish; Ctrl-C stops the sweep, keeps the finished rows
and exits 130; episodes that fail are listed by configuration (and in failures.json) after
the others are written, and the exit code is 1.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from ga_drive_env.friction import parse_patches
from ga_drive_env.highway.bridge import ELLIPSE_FITS, MAPPINGS, BridgeConfig
from ga_drive_env.scenarios import SCENARIO_NAMES
from ga_drive_env.suites import suites
from ga_drive_env.tracks.procedural import SEED_MAX
from planners.cli.parser import CommandParser
from planners.errors import ConfigError
from planners.evaluation.episode import EvalConfig
from planners.evaluation.highway import HighwayEvalConfig, highway_env_id
from planners.evaluation.jobs import DEFAULT_THREADS
from planners.evaluation.pool import BACKENDS
from planners.evaluation.sweep import RunOptions, run_sweep
from planners.registry import policy_names

URBAN = "urban"
URBAN_ONLY = ("scenario", "mu", "video", "suite", "episodes")
"""Options that only apply to ``--env urban``."""
HIGHWAY_ONLY = ("mapping", "ellipse")
"""Options that only apply to ``--env highway:<id>``."""
GRID_ONLY = ("scenario", "v_ref", "mu", "mu_profile", "track", "seeds", "time_limit")
"""Options a suite run does not take: the suite sets every episode."""
DEFAULT_SCENARIO = "lap"
DEFAULT_V_REF = 8.0
INTERRUPTED = 130
"""Exit code of a run stopped by Ctrl-C (128 + SIGINT)."""
FLAGS = {
    "policies": "--policy", "scenarios": "--scenario", "v_refs": "--v-ref", "mus": "--mu",
    "seeds": "--seeds", "track": "--track", "time_limit": "--time-limit",
    "friction_patches": "--mu-profile", "workers": "--workers", "bridge": "--env",
    "out": "--out", "run_name": "--run-name", "overwrite": "--overwrite", "backend": "--backend",
    "ray_address": "--ray-address", "threads": "--threads", "suite": "--suite",
    "n_episodes": "--episodes",
}
"""The option of each field of EvalConfig, HighwayEvalConfig and RunOptions."""


def build_parser() -> argparse.ArgumentParser:
    """The command line."""
    p = CommandParser(prog="ga-drive-evaluate", description=__doc__)
    p.add_argument("--env", default=URBAN,
                   help="urban (GaDrive/UrbanLap-v0, default) or highway:<highway-env id>, "
                        "e.g. highway:racetrack-v1 (its road as our Track, its traffic)")
    p.add_argument("--mapping", choices=MAPPINGS, default=MAPPINGS[0],
                   help="highway: how our inputs drive highway-env's car (default: emulate)")
    p.add_argument("--ellipse", choices=ELLIPSE_FITS, default=ELLIPSE_FITS[0],
                   help="highway: ellipse standing for each 5 m x 2 m car (default: "
                        "circumscribed)")
    p.add_argument("--policy", nargs="+", default=["ga-mpc"],
                   help=f"policies: {', '.join(policy_names())} or MODULE:FACTORY (default: "
                        "ga-mpc); a planner takes its config's fields as NAME:field=value,..., "
                        "e.g. ga-mpc:n_pop=100,n_gen=20 (values: int, float, true/false, text)")
    p.add_argument("--scenario", nargs="+", choices=[*SCENARIO_NAMES, "all"],
                   help=f"scenarios (default: {DEFAULT_SCENARIO} at {DEFAULT_V_REF:g} m/s; "
                        f"'all': {', '.join(SCENARIO_NAMES)})")
    p.add_argument("--suite", choices=list(suites()),
                   help="run a benchmark suite instead of scenarios (docs/benchmark.md): "
                        + "; ".join(f"{name}: {suite.description}"
                                    for name, suite in suites().items()))
    p.add_argument("--episodes", type=int,
                   help="--suite: its first N episodes, each driven by every --policy "
                        "(default: all)")
    p.add_argument("--v-ref", nargs="+", type=float,
                   help="reference speeds [m/s] (default: each scenario's paper values)")
    p.add_argument("--mu", nargs="+", type=float,
                   help="plant frictions (default: each scenario's paper values); with "
                        "--mu-profile, the friction away from the patches")
    p.add_argument("--mu-profile", metavar="S0-S1=MU,...",
                   help="patches of other friction along the road, e.g. 200-235=0.3,345-380=0.3 "
                        "(replaces the scenario's patches; ramps of 2 m at each end)")
    p.add_argument("--track", default="urban_lap",
                   help=f"urban_lap, procedural:N (the generated urban road of seed N in "
                        f"0..{SEED_MAX}) or a centreline file (.csv of x,y [m], .gpx)")
    p.add_argument("--seeds", nargs="+", type=int, default=[0])
    p.add_argument("--time-limit", type=float,
                   help="episode time limit [s] (default: the env's; racetrack: 300 s)")
    p.add_argument("--workers", type=int,
                   help="pool: processes (default 1, capped at min(episodes, cores)); ray: "
                        "tasks at once (default: all cores of a local Ray, no limit on a "
                        "cluster)")
    p.add_argument("--backend", choices=BACKENDS, default="pool",
                   help="pool: this process or a process pool (default); ray: every episode "
                        "a Ray task (needs the 'ray' extra; docs/ray.md)")
    p.add_argument("--ray-address",
                   help="ray: the cluster's HEAD:PORT (default: RAY_ADDRESS, else a local Ray "
                        "started for the run)")
    p.add_argument("--threads", type=int,
                   help=f"numba threads of each episode's planner (default {DEFAULT_THREADS}: "
                        "real time holds on a busy machine; more only help on idle cores)")
    p.add_argument("--out", type=Path, default=Path("results"), help="parent output folder")
    p.add_argument("--run-name",
                   help="folder under --out: letters, digits, '-', '_', '.' (default: "
                        "scenarios_policies_seeds_time, other characters made '-'); an "
                        "existing folder is never overwritten: a suffix -2, -3, ... is added")
    p.add_argument("--overwrite", action="store_true",
                   help="write into the existing --run-name folder (needs --run-name)")
    p.add_argument("--video", action="store_true", help="also write a GIF of the first episode")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def run_options(args: argparse.Namespace) -> RunOptions:
    """The parsed arguments' :class:`RunOptions` (ConfigError naming a bad field)."""
    return RunOptions(out=args.out, run_name=args.run_name, overwrite=args.overwrite,
                      workers=args.workers, backend=args.backend, ray_address=args.ray_address,
                      threads=args.threads, figures=not args.no_figures, video=args.video,
                      progress=not args.quiet)


def given(parser: argparse.ArgumentParser, args: argparse.Namespace,
          names: Sequence[str]) -> list[str]:
    """The options among ``names`` (argument names) given other values than their defaults."""
    return [f"--{n.replace('_', '-')}" for n in names
            if getattr(args, n) != parser.get_default(n)]


def config_from_args(parser: argparse.ArgumentParser, args: argparse.Namespace) -> EvalConfig:
    """The parsed arguments of an ``--env urban`` run as an EvalConfig (ValueError)."""
    if given(parser, args, HIGHWAY_ONLY):
        raise ValueError("--mapping and --ellipse only apply to --env highway:<id>")
    if args.suite is not None or args.episodes is not None:
        wrong = given(parser, args, GRID_ONLY)
        if wrong and args.suite is not None:
            raise ValueError(f"{', '.join(wrong)} do not apply to --suite (the suite sets "
                             "every episode)")
        return EvalConfig(policies=tuple(args.policy), suite=args.suite,
                          n_episodes=args.episodes)
    if args.scenario is None:
        scenarios = (DEFAULT_SCENARIO,)
        v_refs = tuple(args.v_ref) if args.v_ref else (DEFAULT_V_REF,)
    else:
        scenarios = SCENARIO_NAMES if "all" in args.scenario else tuple(args.scenario)
        v_refs = tuple(args.v_ref) if args.v_ref else None
    try:
        patches = parse_patches(args.mu_profile) if args.mu_profile else None
    except ValueError as err:
        raise ConfigError.of("EvalConfig", "friction_patches", err) from None
    return EvalConfig(policies=tuple(args.policy), scenarios=scenarios, v_refs=v_refs,
                      mus=tuple(args.mu) if args.mu else None, seeds=tuple(args.seeds),
                      track=args.track, time_limit=args.time_limit,
                      friction_patches=patches)


def highway_config_from_args(parser: argparse.ArgumentParser, args: argparse.Namespace
                             ) -> HighwayEvalConfig:
    """Parsed arguments of a ``--env highway:...`` run as a HighwayEvalConfig (ValueError)."""
    env_id = highway_env_id(args.env)
    wrong = given(parser, args, (*URBAN_ONLY, "track"))
    if wrong:
        raise ValueError(f"{', '.join(wrong)} only apply to --env {URBAN}")
    if args.v_ref and len(args.v_ref) > 1:
        raise ValueError("--env highway:... takes one --v-ref")
    bridge = BridgeConfig(env_id=env_id, duration=args.time_limit, mapping=args.mapping,
                          ellipse=args.ellipse, **({"v_ref": args.v_ref[0]} if args.v_ref else {}))
    return HighwayEvalConfig(policies=tuple(args.policy), seeds=tuple(args.seeds), bridge=bridge,
                             record_plans=not args.no_figures)


def message(err: ValueError) -> str:
    """The error in the command's terms: a named field's option stands for the field."""
    if isinstance(err, ConfigError):
        return err.named(FLAGS.get(err.field, err.field))
    return str(err)


def say(text: str) -> None:
    """A status line on stderr (stdout keeps the tables)."""
    print(text, file=sys.stderr, flush=True)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit code (2: bad options, 1: failed episodes, 130: Ctrl-C)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        options = run_options(args)
        make_config = config_from_args if args.env == URBAN else highway_config_from_args
        config = make_config(parser, args)
    except ValueError as err:
        parser.error(message(err))
    try:
        outcome = run_sweep(config, options, say)
    except (ConnectionError, ImportError, ValueError) as err:  # Ray: no cluster, too few CPUs
        say(f"ga-drive-evaluate: error: {message(err)}")
        return 2
    except KeyboardInterrupt:  # outside the sweep (Ray start-up, writing the figures)
        say("interrupted")
        return INTERRUPTED
    if outcome.table is not None:
        print(outcome.table)
    print(f"\nwrote {len(outcome.files)} files to {outcome.run_dir}")
    results = outcome.results
    return INTERRUPTED if results.interrupted else 1 if results.failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
