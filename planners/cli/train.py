"""Train PPO (default) or SAC on the batched GaDrive/UrbanLap-v0 env.

ga-drive-train --out results/train_ppo                        # the shipped PPO (seed 0)
ga-drive-train --seeds 0 1 2 --workers 2 --out results/train_seeds   # one run per seed
ga-drive-train --seeds 0 1 2 --backend ray --out results/train_seeds  # one Ray task per seed
ga-drive-train --algorithm sac --timesteps 300000 --n-envs 4 --out results/train_sac
ga-drive-train --resume results/train_ppo      # continue an interrupted run from its checkpoint

Ctrl-C stops a run at the next step and writes its checkpoint and training.json (exit 130);
--resume continues it with its own config (only --timesteps may change the target).
"""

from __future__ import annotations

import argparse
import dataclasses
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path

from planners.cli.parser import CommandParser
from planners.errors import ConfigError
from planners.evaluation.pool import BACKENDS, worker_count
from planners.evaluation.sweep import RunOptions
from planners.extras import missing_extra
from planners.training.train import TrainConfig, evaluation_schedule, resume_config

OPTION_FIELDS = {"algorithm": "algorithm", "timesteps": "total_timesteps", "n_envs": "n_envs",
                 "scenarios": "scenarios", "mus": "mus", "v_ref_range": "v_ref_range",
                 "action_mode": "action_mode", "reward": "reward", "seed": "seed",
                 "eval_freq": "eval_freq", "n_steps": "n_steps", "batch_size": "batch_size"}
"""Option dest -> the TrainConfig field it sets."""
NOT_WITH_RESUME = ("seeds", "out", "overwrite", "workers", "backend", "ray_address")
"""Options --resume refuses: the run continues in its own folder, in this process."""
CPU_WHEEL = "pip install torch --index-url https://download.pytorch.org/whl/cpu"
"""The install line of torch's CPU build."""


def torch_build_lines(version: str, cuda: str | None, gpu_found: bool) -> list[str]:
    """The line naming the torch build, and a warning for a CUDA build without a GPU.

    Args:
        version: ``torch.__version__``.
        cuda: ``torch.version.cuda`` (None for a CPU build).
        gpu_found: ``torch.cuda.is_available()``.
    """
    build = "CPU build" if cuda is None else f"CUDA {cuda} build"
    lines = [f"torch {version} ({build})"]
    if cuda is not None and not gpu_found:
        lines.append(f"warning: this CUDA build of torch finds no GPU; training runs on the "
                     f"CPU either way, and the CPU build is a far smaller install: {CPU_WHEEL}")
    return lines


def torch_build_report() -> list[str]:
    """:func:`torch_build_lines` of the installed torch."""
    import torch

    return torch_build_lines(torch.__version__, torch.version.cuda, torch.cuda.is_available())


def build_parser() -> argparse.ArgumentParser:
    """The command line; defaults are :class:`~planners.training.train.TrainConfig`'s."""
    d = TrainConfig()
    p = CommandParser(prog="ga-drive-train", description=__doc__,
                      formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--algorithm", choices=["ppo", "sac"], default=d.algorithm)
    p.add_argument("--timesteps", type=int, default=d.total_timesteps,
                   help=f"environment steps, all cars together (default {d.total_timesteps})")
    p.add_argument("--n-envs", type=int, default=d.n_envs, help="cars of the batched env")
    p.add_argument("--scenarios", nargs="+", default=list(d.scenarios),
                   help="scenario of each car, cycled ('course': the training obstacle course)")
    p.add_argument("--mus", nargs="+", type=float, default=list(d.mus),
                   help="plant friction of each car, cycled")
    p.add_argument("--v-ref-range", nargs=2, type=float, default=list(d.v_ref_range))
    p.add_argument("--action-mode", choices=["rate", "absolute"], default=d.action_mode)
    p.add_argument("--reward", choices=["shaped", "paper_cost"], default=d.reward)
    p.add_argument("--seed", type=int, default=d.seed, help="seed of one run")
    p.add_argument("--seeds", nargs="+", type=int,
                   help="one run per seed, each in OUT/seed<N>, and a summary of the seeds")
    p.add_argument("--workers", type=int,
                   help="runs in parallel with --seeds (pool default 1, capped at min(runs, "
                        "cores); ray default: all cores of a local Ray, no limit on a cluster)")
    p.add_argument("--backend", choices=BACKENDS, default="pool",
                   help="pool: this process or a process pool (default); ray: each run a Ray "
                        "task (needs the 'ray' extra; docs/ray.md)")
    p.add_argument("--ray-address",
                   help="ray: the cluster's HEAD:PORT (default: RAY_ADDRESS, else a local Ray)")
    p.add_argument("--eval-freq", type=int, default=d.eval_freq)
    p.add_argument("--n-steps", type=int, default=d.n_steps, help="PPO rollout per car")
    p.add_argument("--batch-size", type=int, default=d.batch_size)
    p.add_argument("--out", default=d.out, help="output folder (must not exist)")
    p.add_argument("--overwrite", action="store_true", help="write into an existing --out")
    p.add_argument("--resume", metavar="RUN_FOLDER",
                   help="continue the run in RUN_FOLDER from its checkpoint, with its config "
                        "(a training option given too must match it; --timesteps may raise "
                        "the target)")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no evaluation lines")
    return p


def given_options(argv: Sequence[str] | None) -> set[str]:
    """The dests of the options given on the command line (not left at their default)."""
    bare = build_parser()
    for action in bare._actions:
        action.default = argparse.SUPPRESS
    return set(vars(bare.parse_args(argv)))


def resumed_run(p: argparse.ArgumentParser, args: argparse.Namespace,
                given: set[str]) -> tuple[TrainConfig, int]:
    """``--resume``'s run: its config and its checkpoint's step (exit 2 on a contradiction)."""
    refused = sorted(given & set(NOT_WITH_RESUME))
    if refused:
        p.error(f"--resume continues the run in its own folder: "
                f"--{refused[0].replace('_', '-')} does not apply")
    try:
        cfg, done = resume_config(Path(args.resume))
    except ValueError as err:
        p.error(f"--resume: {err}")
    for dest in sorted(given & set(OPTION_FIELDS) - {"timesteps"}):
        value = _field_value(getattr(args, dest))
        if value != getattr(cfg, OPTION_FIELDS[dest]):
            p.error(f"--{dest.replace('_', '-')} {value} differs from the run's "
                    f"{getattr(cfg, OPTION_FIELDS[dest])} (--resume keeps the run's config; "
                    "only --timesteps may change)")
    if "timesteps" in given:
        try:
            cfg = dataclasses.replace(cfg, total_timesteps=args.timesteps)
        except (TypeError, ValueError) as err:
            p.error(str(err))
    if cfg.total_timesteps <= done:
        p.error(f"--resume: {args.resume} is at step {done} of its {cfg.total_timesteps}; "
                f"pass --timesteps above {done} to train on")
    return cfg, done


def _field_value(value):
    return tuple(value) if isinstance(value, list) else value


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    p = build_parser()
    args = p.parse_args(argv)
    command = "ga-drive-train " + shlex.join(sys.argv[1:] if argv is None else list(argv))
    start = 0
    if args.resume is not None:
        cfg, start = resumed_run(p, args, given_options(argv))
        runs = [cfg]
    else:
        try:
            cfg = TrainConfig(**{field: _field_value(getattr(args, dest))
                                 for dest, field in OPTION_FIELDS.items()},
                              out=args.out, extra={"command": command})
            runs = [dataclasses.replace(cfg, seed=s, out=str(Path(args.out) / f"seed{s}"))
                    for s in args.seeds] if args.seeds is not None else [cfg]
        except (TypeError, ValueError) as err:
            p.error(str(err))
        if args.seeds is not None and len(set(args.seeds)) != len(args.seeds):
            p.error(f"--seeds must be distinct (one folder per seed), got {args.seeds}")
        if Path(args.out).exists() and not args.overwrite:
            p.error(f"--out {args.out} exists; choose a new folder or pass --overwrite")
    try:
        options = RunOptions(workers=args.workers, backend=args.backend,
                             ray_address=args.ray_address, progress=not args.quiet)
    except ConfigError as err:
        p.error(err.named(f"--{err.field.replace('_', '-')}"))
    missing = missing_extra("rl", "ga-drive-train")
    if missing:
        p.exit(2, f"{missing}\n")
    try:
        return run(args, options, runs, start)
    except KeyboardInterrupt:  # outside the runs (Ray start-up, the summary)
        print("interrupted", file=sys.stderr)
        return 130


def run(args: argparse.Namespace, options: RunOptions, runs: Sequence[TrainConfig],
        start: int = 0) -> int:
    """Train the runs (from ``start``), print each one's result, failures, seeds' summary."""
    from planners.training.runs import seed_summary, train_runs

    for line in torch_build_report():
        print(line, file=sys.stderr)
    resume = args.resume is not None
    print((f"resuming at step {start}: " if resume else "") + evaluation_schedule(runs[0], start),
          file=sys.stderr)
    workers = options.sweep_workers(len(runs))
    if options.backend == "pool":
        used = worker_count(workers, len(runs))
        print(f"training {len(runs)} run{'s' if len(runs) > 1 else ''} "
              f"{'in this process' if used == 1 else f'in {used} worker processes'}"
              + ("" if used == workers else
                 f" (--workers {workers} capped at min(runs, cores) = {used})"),
              file=sys.stderr)
    try:
        results = train_runs(runs, workers=workers, progress=options.progress,
                             backend=options.backend, ray_address=options.ray_address,
                             resume=resume)
    except ConnectionError as err:  # Ray: no cluster at the address
        print(f"ga-drive-train: error: {err}", file=sys.stderr)
        return 2
    finished = [r for r in results if not r.interrupted]
    for r in results:
        if r.interrupted:  # the bar is closed: this starts on its own line
            print(f"interrupted at step {r.timesteps} of {runs[0].total_timesteps}: "
                  f"checkpoint {r.final_model}, {r.out / 'training.json'}; continue with "
                  f"ga-drive-train --resume {shlex.quote(str(r.out))}", file=sys.stderr)
        else:
            print(f"{r.out}: {r.timesteps} steps in {r.wall_time_s:.0f} s "
                  f"({r.steps_per_s:.0f} steps/s); best model {r.best_model}")
    for failure in results.failures:
        print(f"failed: {failure}\n{failure.traceback}", file=sys.stderr)
    if results.interrupted:
        print(f"interrupted: {len(finished)} of {len(runs)} runs finished", file=sys.stderr)
    if args.seeds is not None and finished:
        print(seed_summary(finished, Path(args.out)))
    if results.interrupted or len(finished) < len(results):
        return 130
    return 1 if results.failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
