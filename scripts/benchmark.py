"""Benchmarks (SPEC §8): env steps/s against highway-env, and planner plans/s.

ga-drive-benchmark env        # UrbanLap-v0 and highway-env racetrack-v0, same run
ga-drive-benchmark planner    # GA-MPC and MPPI plans/s, both cores and one core
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

import gymnasium as gym

import ga_drive_env
from ga_drive_env.benchmark import time_steps


def bench_env(n_steps: int, highway_steps: int) -> dict:
    """Steps/s of UrbanLap-v0 (random actions, no render) and of racetrack-v0 if installed."""
    out = {"urban_lap_steps_per_s": time_steps(
        lambda: gym.make(ga_drive_env.ENV_ID, scenario="traffic", randomize=True), n_steps)}
    try:
        import highway_env  # noqa: F401  (registers racetrack-v0)
    except ImportError:
        out["racetrack_steps_per_s"] = None
        return out
    os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
    gym.register_envs(highway_env)
    out["racetrack_steps_per_s"] = time_steps(lambda: gym.make("racetrack-v0"), highway_steps,
                                              warmup=5)
    out["ratio"] = out["urban_lap_steps_per_s"] / out["racetrack_steps_per_s"]
    return out


def bench_planner(threads: int | None, n_plans: int) -> dict:
    """Plans/s of the planners; with ``threads`` set, in a child with that many numba threads."""
    if threads is not None:
        env = dict(os.environ, NUMBA_NUM_THREADS=str(threads))
        cmd = [sys.executable, "-m", "scripts.benchmark", "planner", "--plans", str(n_plans),
               "--inner"]
        done = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
        return json.loads(done.stdout.strip().splitlines()[-1])
    from planners.timing import time_planners

    return time_planners(n_plans=n_plans)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; prints a table and writes JSON with ``--json``."""
    p = argparse.ArgumentParser(prog="ga-drive-benchmark", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("what", choices=["env", "planner"])
    p.add_argument("--steps", type=int, default=20_000, help="UrbanLap steps to time")
    p.add_argument("--highway-steps", type=int, default=300, help="racetrack-v0 steps to time")
    p.add_argument("--plans", type=int, default=500, help="plans to time per planner")
    p.add_argument("--json", type=Path, help="also write the figures here")
    p.add_argument("--inner", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.what == "env":
        result = bench_env(args.steps, args.highway_steps)
        print(f"UrbanLap-v0     {result['urban_lap_steps_per_s']:12.0f} steps/s")
        if result.get("racetrack_steps_per_s"):
            print(f"racetrack-v0    {result['racetrack_steps_per_s']:12.1f} steps/s")
            print(f"ratio           {result['ratio']:12.0f} x")
        else:
            print("racetrack-v0    highway-env not installed")
    else:
        if args.inner:
            print(json.dumps(bench_planner(None, args.plans)))
            return 0
        result = {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count(),
                  "all_cores": bench_planner(os.cpu_count(), args.plans),
                  "one_core": bench_planner(1, args.plans)}
        print(f"{'planner':10s} {'threads':>8s} {'plans/s':>10s} {'ms/plan':>9s} "
              f"{'rollout %':>10s}")
        for label in ("all_cores", "one_core"):
            for name, row in result[label].items():
                print(f"{name:10s} {row['threads']:8d} {row['plans_per_s']:10.0f} "
                      f"{1e3 / row['plans_per_s']:9.2f} {100 * row['rollout_share']:10.0f}")
    if args.json:
        args.json.write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
