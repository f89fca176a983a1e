"""Train PPO (default) or SAC on the batched GaDrive/UrbanLap-v0 env.

ga-drive-train --out results/train_ppo                        # the shipped PPO (seed 0)
ga-drive-train --seeds 0 1 2 --workers 2 --out results/train_seeds   # one run per seed
ga-drive-train --seeds 0 1 2 --backend ray --out results/train_seeds  # one Ray task per seed
ga-drive-train --algorithm sac --timesteps 300000 --n-envs 4 --out results/train_sac
"""

from __future__ import annotations

import argparse
import dataclasses
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path

from planners.errors import ConfigError
from planners.evaluation.pool import BACKENDS, worker_count
from planners.evaluation.sweep import RunOptions
from planners.extras import missing_extra
from planners.training.train import TrainConfig


def build_parser() -> argparse.ArgumentParser:
    """The command line; defaults are :class:`~planners.training.train.TrainConfig`'s."""
    d = TrainConfig()
    p = argparse.ArgumentParser(prog="ga-drive-train", description=__doc__,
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
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    p = build_parser()
    args = p.parse_args(argv)
    command = "ga-drive-train " + shlex.join(sys.argv[1:] if argv is None else list(argv))
    try:
        cfg = TrainConfig(algorithm=args.algorithm, total_timesteps=args.timesteps,
                          n_envs=args.n_envs, scenarios=tuple(args.scenarios),
                          mus=tuple(args.mus), v_ref_range=tuple(args.v_ref_range),
                          action_mode=args.action_mode, reward=args.reward, seed=args.seed,
                          eval_freq=args.eval_freq, n_steps=args.n_steps,
                          batch_size=args.batch_size, out=args.out,
                          extra={"command": command})
        seeds = [args.seed] if args.seeds is None else args.seeds
        runs = [dataclasses.replace(cfg, seed=s, out=str(Path(args.out) / f"seed{s}"))
                for s in seeds] if args.seeds is not None else [cfg]
    except (TypeError, ValueError) as err:
        p.error(str(err))
    if args.seeds is not None and len(set(args.seeds)) != len(args.seeds):
        p.error(f"--seeds must be distinct (one folder per seed), got {args.seeds}")
    try:
        options = RunOptions(workers=args.workers, backend=args.backend,
                             ray_address=args.ray_address, progress=not args.quiet)
    except ConfigError as err:
        p.error(err.named(f"--{err.field.replace('_', '-')}"))
    if Path(args.out).exists() and not args.overwrite:
        p.error(f"--out {args.out} exists; choose a new folder or pass --overwrite")
    missing = missing_extra("rl", "ga-drive-train")
    if missing:
        p.exit(2, f"{missing}\n")
    try:
        return run(args, options, runs)
    except KeyboardInterrupt:  # outside the runs (Ray start-up, the summary)
        print("interrupted", file=sys.stderr)
        return 130


def run(args: argparse.Namespace, options: RunOptions, runs: Sequence[TrainConfig]) -> int:
    """Train the runs, print each one's result, the failures and the seeds' summary."""
    from planners.training.runs import seed_summary, train_runs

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
                             backend=options.backend, ray_address=options.ray_address)
    except ConnectionError as err:  # Ray: no cluster at the address
        print(f"ga-drive-train: error: {err}", file=sys.stderr)
        return 2
    for r in results:
        print(f"{r.out}: {r.timesteps} steps in {r.wall_time_s:.0f} s "
              f"({r.steps_per_s:.0f} steps/s); best model {r.best_model}")
    for failure in results.failures:
        print(f"failed: {failure}\n{failure.traceback}", file=sys.stderr)
    if results.interrupted:
        print(f"interrupted: {len(results)} of {len(runs)} runs finished", file=sys.stderr)
    if args.seeds is not None and results:
        print(seed_summary(results, Path(args.out)))
    if results.interrupted:
        return 130
    return 1 if results.failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
