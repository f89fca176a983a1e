"""Run policies on the paper's scenarios and write metrics, tables and figures.

Examples:
    ga-drive-evaluate                                  # GA-MPC, lap at 8 m/s
    ga-drive-evaluate --policy ga-mpc mppi pure-pursuit --scenario all --workers 2
    ga-drive-evaluate --scenario friction --mu 0.3 0.7 --video
    ga-drive-evaluate --policy ga-mpc ga-mpc:n_pop=100,n_gen=20 --scenario parked
    ga-drive-evaluate --env highway:racetrack-v0 --policy ga-mpc mppi pure-pursuit --seeds 0 1
    ga-drive-evaluate --scenario all --seeds 0 1 2 --backend ray    # local Ray, all cores
    ga-drive-evaluate --scenario all --backend ray --ray-address HEAD:6379   # a cluster

Every option is checked before the first episode (exit 2, nothing written). Rows are
appended to metrics.csv as episodes finish; Ctrl-C stops the sweep, keeps the finished rows
and exits 130; episodes that fail are listed by configuration (and in failures.json) after
the others are written, and the exit code is 1.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import math
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from ga_drive_env.config import EnvConfig
from ga_drive_env.friction import FrictionProfile, parse_patches
from ga_drive_env.highway.bridge import ELLIPSE_FITS, MAPPINGS, BridgeConfig
from ga_drive_env.scenarios import SCENARIO_NAMES
from ga_drive_env.tracks.track import load_track
from planners.cli.common import RL_EXTRA_HINT, missing_modules
from planners.evaluation.episode import EvalConfig, evaluate, record_frames
from planners.evaluation.highway import (
    HighwayEvalConfig,
    evaluate_highway,
    highway_env_id,
    policy_table,
    write_highway_report,
)
from planners.evaluation.plots import write_figures
from planners.evaluation.pool import (
    BACKENDS,
    DEFAULT_THREADS,
    JobResults,
    numba_cache_is_cold,
    worker_count,
)
from planners.evaluation.report import (
    MetricsAppender,
    markdown_table,
    write_config,
    write_gif,
    write_metrics,
    write_summary,
)
from planners.registry import RL_ALGORITHMS, policy_names, validate_policy_name

URBAN = "urban"
URBAN_ONLY = ("scenario", "mu", "video")
"""Options that only apply to ``--env urban``."""
DEFAULT_SCENARIO = "lap"
DEFAULT_V_REF = 8.0
MAX_SEED = 2**32 - 1
"""Largest seed numpy's generators take."""
INTERRUPTED = 130
"""Exit code of a run stopped by Ctrl-C (128 + SIGINT)."""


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
                   help="plant frictions (default: each scenario's paper values); with "
                        "--mu-profile, the friction away from the patches")
    p.add_argument("--mu-profile", metavar="S0-S1=MU,...",
                   help="patches of other friction along the road, e.g. 200-235=0.3,345-380=0.3 "
                        "(replaces the scenario's patches; ramps of 2 m at each end)")
    p.add_argument("--track", default="urban_lap", help="urban_lap or a CSV of x,y [m]")
    p.add_argument("--seeds", nargs="+", type=int, default=[0])
    p.add_argument("--time-limit", type=float,
                   help="episode time limit [s] (default: the env's; racetrack-v0: 300 s)")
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
                   help="folder under --out, a plain name (default: scenario_policy_seed_time); "
                        "an existing folder is never overwritten: a suffix -2, -3, ... is added")
    p.add_argument("--overwrite", action="store_true",
                   help="write into an existing --run-name folder instead of a new one")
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
    check_seeds(args.seeds)
    extra = {"backend": args.backend, "threads": args.threads or DEFAULT_THREADS}
    if args.backend == "ray" and (args.ray_address or os.environ.get("RAY_ADDRESS")):
        extra["ray_address"] = args.ray_address or os.environ["RAY_ADDRESS"]
    config = EvalConfig(policies=tuple(args.policy), scenarios=scenarios, v_refs=v_refs,
                        mus=tuple(args.mu) if args.mu else None, seeds=tuple(args.seeds),
                        track=args.track, time_limit=args.time_limit,
                        workers=args.workers or 1, extra=extra,
                        friction_patches=(parse_patches(args.mu_profile)
                                          if args.mu_profile else None))
    check_sweep(config)
    return config


def check_seeds(seeds: Sequence[int]) -> None:
    """ValueError unless every seed is an integer in [0, 2**32 - 1]."""
    for seed in seeds:
        if not 0 <= seed <= MAX_SEED:
            raise ValueError(f"--seeds must be integers in [0, {MAX_SEED}], got {seed}")


def check_sweep(config: EvalConfig) -> None:
    """Check what an episode would find wrong only when it starts, before any runs.

    Each distinct env configuration is built as an :class:`EnvConfig` (friction, speed,
    time limit in range); SB3 policies need the ``rl`` extra and a readable model file.

    Raises:
        ValueError: naming the option and the value (or the install command).
    """
    if config.time_limit is not None and not (math.isfinite(config.time_limit)
                                              and config.time_limit > 0):
        raise ValueError(f"--time-limit must be > 0 s, got {config.time_limit:g}")
    check_seeds(config.seeds)
    envs = {(s.scenario, s.v_ref, s.mu) for s in config.episodes()}
    length = load_track(config.track).length
    for scenario, v_ref, mu in sorted(envs):
        try:
            EnvConfig(scenario=scenario, v_ref=v_ref, mu=mu, track=config.track,
                      time_limit=config.time_limit)
        except (TypeError, ValueError) as err:
            option = {"mu": "--mu", "v_ref": "--v-ref", "time_limit": "--time-limit"}
            name = next((o for k, o in option.items() if f".{k} " in str(err)), "option")
            raise ValueError(f"{name}: {err}") from None
        if config.friction_patches is not None:
            try:
                FrictionProfile(base=mu, patches=config.friction_patches).check_on(length)
            except ValueError as err:
                raise ValueError(f"--mu-profile: {err}") from None
    check_policy_files(config.policies)


def check_policy_files(policies: Sequence[str]) -> None:
    """SB3 policies (``ppo``, ``ppo:PATH``, ``sac:PATH``): the rl extra and the model file."""
    sb3 = [p for p in policies if p.partition(":")[0] in RL_ALGORITHMS]
    if not sb3:
        return
    missing = missing_modules(("torch", "stable_baselines3"))
    if missing:
        raise ValueError(f"policy {sb3[0]!r} needs the 'rl' extra ({', '.join(missing)} "
                         f"missing): {RL_EXTRA_HINT}")
    from planners.rl.model_file import read_metadata
    from planners.rl.policy import shipped_model_path

    for name in sb3:
        algorithm, _, path = name.partition(":")
        try:
            meta = read_metadata(path or shipped_model_path())
        except ValueError as err:  # naming the file: missing, not a model file, ...
            raise ValueError(f"policy {name!r}: {err}") from None
        if meta.algorithm != algorithm:
            raise ValueError(f"policy {name!r}: the file holds a {meta.algorithm} policy; use "
                             f"{meta.algorithm}:{path}")


def check_run_options(args: argparse.Namespace) -> None:
    """ValueError for a run name with a path in it, bad counts or Ray options without Ray."""
    if args.run_name is not None:
        name = args.run_name
        separators = [c for c in ("/", os.sep, os.altsep, "\0") if c and c in name]
        if not name.strip() or name in (".", "..") or separators:
            raise ValueError(f"--run-name must be a plain folder name (no path separators, "
                             f"not '.' or '..'), got {name!r}")
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    if args.threads is not None:
        import numba

        top = numba.config.NUMBA_NUM_THREADS
        if args.threads < 1 or (args.backend == "pool" and args.threads > top):
            raise ValueError(f"--threads must be in [1, {top}] (numba's threads on this "
                             f"machine), got {args.threads}")
    if args.backend != "ray" and args.ray_address:
        raise ValueError("--ray-address only applies to --backend ray")
    if args.backend == "ray" and missing_modules(("ray",)):
        from planners.evaluation.ray_backend import INSTALL_HINT

        raise ValueError(INSTALL_HINT)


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
    if args.backend == "ray":
        raise ValueError(f"--backend ray applies to --env {URBAN} only")
    if missing_modules(("highway_env",)):
        raise ValueError("--env highway:... needs the 'highway' extra: "
                         "pip install -e '.[highway]'")
    check_seeds(args.seeds)
    bridge = BridgeConfig(env_id=env_id, duration=args.time_limit, mapping=args.mapping,
                          ellipse=args.ellipse, **({"v_ref": args.v_ref[0]} if args.v_ref else {}))
    config = HighwayEvalConfig(policies=tuple(args.policy), seeds=tuple(args.seeds),
                               bridge=bridge, workers=args.workers or 1,
                               record_plans=not args.no_figures)
    check_policy_files(config.policies)
    return config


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


def run_name(args: argparse.Namespace, scenarios: Sequence[str],
             policies: Sequence[str], seeds: Sequence[int]) -> str:
    """``--run-name``, or scenario_policy_seed_timestamp made safe as a folder name."""
    if args.run_name:
        return args.run_name
    stamp = time.strftime("%Y%m%d-%H%M%S")
    name = (f"{'+'.join(scenarios)}_{'+'.join(policies)}"
            f"_seed{'+'.join(map(str, seeds))}_{stamp}")
    return name.replace(":", "-").replace("/", "-").replace(os.sep, "-")


def _open_run_dir(args: argparse.Namespace, name: str) -> Path | None:
    try:
        run_dir = create_run_dir(args.out, name, args.overwrite)
    except OSError as err:
        print(f"ga-drive-evaluate: error: cannot write to --out {args.out}: "
              f"{err.strerror or err}", file=sys.stderr)
        return None
    if run_dir.name != name:
        print(f"{args.out / name} exists: writing to {run_dir} (--overwrite to reuse it)",
              file=sys.stderr)
    return run_dir


def say(text: str) -> None:
    """A status line on stderr (stdout keeps the tables)."""
    print(text, file=sys.stderr, flush=True)


def execution_line(args: argparse.Namespace, n_jobs: int, workers: int, ray_info=None) -> str:
    """What the sweep runs on: workers started (and why), or the Ray it uses."""
    threads = args.threads or DEFAULT_THREADS
    per = f"{threads} numba thread{'s' if threads > 1 else ''} each"
    noun = f"{n_jobs} episode{'s' if n_jobs > 1 else ''}"
    if ray_info is not None:
        limit = "" if workers >= n_jobs else f", at most {workers} at once"
        return f"running {noun} as Ray tasks on {ray_info.describe()}{limit}, {per}"
    used = worker_count(workers, n_jobs)
    why = ("" if args.workers is None or used == args.workers else
           f" (--workers {args.workers} capped at min(episodes, cores) = {used})")
    where = "in this process" if used == 1 else f"in {used} worker processes"
    return f"running {noun} {where}{why}, {per}"


def sweep_workers(args: argparse.Namespace, n_jobs: int) -> int:
    """``--workers``, or the backend's default (pool: 1; local Ray: the cores; cluster: all)."""
    if args.workers is not None:
        return args.workers
    if args.backend == "pool":
        return 1
    from planners.evaluation.ray_backend import resolve_address

    return n_jobs if resolve_address(args.ray_address) else (os.cpu_count() or 1)


def ray_session(args: argparse.Namespace, workers: int):
    """The Ray of a ``--backend ray`` run (a null context for the pool)."""
    if args.backend != "ray":
        return contextlib.nullcontext()
    from planners.evaluation.ray_backend import session

    return session(args.ray_address, num_cpus=workers * (args.threads or DEFAULT_THREADS))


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


def report_outcome(results: JobResults, n_jobs: int, run_dir: Path) -> int:
    """Print interruption and failures, write failures.json; the exit code."""
    code = 0
    if results.failures:
        path = run_dir / "failures.json"
        path.write_text(json.dumps([{"episode": f.label, "error": f.error,
                                     "traceback": f.traceback} for f in results.failures],
                                   indent=2))
        say(f"{len(results.failures)} of {n_jobs} episodes failed (tracebacks in {path}):")
        for failure in results.failures:
            say(f"  {failure}")
        code = 1
    if results.interrupted:
        say(f"interrupted: {len(results)} of {n_jobs} episodes finished; their rows are in "
            f"{run_dir / 'metrics.csv'}")
        code = INTERRUPTED
    return code


def main_highway(args: argparse.Namespace, config: HighwayEvalConfig) -> int:
    """The ``--env highway:...`` run: episodes over seeds, metrics, summary and top views."""
    name = run_name(args, (config.bridge.env_id,), config.policies, config.seeds)
    run_dir = _open_run_dir(args, name)
    if run_dir is None:
        return 2
    n_jobs = len(config.episodes())
    say(execution_line(args, n_jobs, config.workers))
    write_config(config, run_dir)
    results = evaluate_highway(config, progress=not args.quiet)
    files = write_metrics(results, run_dir)
    code = report_outcome(results, n_jobs, run_dir)
    if results and code != INTERRUPTED:
        files += write_highway_report(results, config.bridge, run_dir,
                                      f"ga-drive on highway-env {config.bridge.env_id}: {name}",
                                      figures=not args.no_figures)
        print(policy_table(results))
    print(f"\nwrote {len(files)} files to {run_dir}")
    return code


def main_urban(args: argparse.Namespace, config: EvalConfig) -> int:
    """The urban-lap sweep: episodes streamed to metrics.csv, then tables and figures."""
    n_jobs = len(config.episodes())
    workers = sweep_workers(args, n_jobs)
    config = dataclasses.replace(config, workers=workers)
    try:
        session = ray_session(args, workers)
        if args.backend == "ray":
            say("starting Ray..." if not (args.ray_address or os.environ.get("RAY_ADDRESS"))
                else "connecting to Ray...")
        with session as ray_info:
            threads = args.threads or DEFAULT_THREADS
            if ray_info is not None and threads > ray_info.node_cpus:
                raise ValueError(f"--threads {threads}: the largest node of "
                                 f"{ray_info.describe()} has {ray_info.node_cpus} CPUs")
            name = run_name(args, config.scenarios, config.policies, config.seeds)
            run_dir = _open_run_dir(args, name)
            if run_dir is None:
                return 2
            say(execution_line(args, n_jobs, workers, ray_info))
            if cold_kernels(config.policies):
                say("compiling kernels (first run only): the first episodes take longer")
            write_config(config, run_dir)
            start = time.perf_counter()
            results = evaluate(config, progress=not args.quiet, backend=args.backend,
                               ray_address=args.ray_address, threads=args.threads,
                               on_result=MetricsAppender(run_dir / "metrics.csv"))
            wall = time.perf_counter() - start
    except (ConnectionError, ImportError, ValueError) as err:  # Ray: no cluster, too few CPUs
        say(f"ga-drive-evaluate: error: {err}")
        return 2
    files = write_metrics(results, run_dir)
    files.append(write_summary([r.metrics for r in results], run_dir,
                               f"ga-drive evaluation {name}"))
    code = report_outcome(results, n_jobs, run_dir)
    if results and code != INTERRUPTED:
        if not args.no_figures:
            files += write_figures(results, load_track(config.track), run_dir)
        if args.video and not results.failures:
            _, frames = record_frames(config.episodes()[0])
            files.append(write_gif(frames, run_dir / "episode.gif", fps=10))
        print(markdown_table([r.metrics for r in results]))
    say(f"{len(results)} of {n_jobs} episodes in {wall:.1f} s ({args.backend})")
    print(f"\nwrote {len(files)} files to {run_dir}")
    return code


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit code (2: bad options, 1: failed episodes, 130: Ctrl-C)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        check_run_options(args)
        if args.env != URBAN:
            config = highway_config_from_args(args)
        elif args.mapping != MAPPINGS[0] or args.ellipse != ELLIPSE_FITS[0]:
            raise ValueError("--mapping and --ellipse only apply to --env highway:<id>")
        else:
            config = config_from_args(args)
    except ValueError as err:
        parser.error(str(err))
    try:
        if args.env != URBAN:
            return main_highway(args, config)
        return main_urban(args, config)
    except KeyboardInterrupt:  # outside the sweep (Ray start-up, writing the figures)
        say("interrupted")
        return INTERRUPTED


if __name__ == "__main__":
    raise SystemExit(main())
