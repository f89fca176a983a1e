"""Train PPO (default) or SAC on GaDrive/UrbanLap-v0 over a scenario mix.

ga-drive-train --timesteps 1000000 --out results/train_ppo
ga-drive-train --algorithm sac --timesteps 200000 --n-envs 1
"""

from __future__ import annotations

import argparse
import shlex
import sys
from collections.abc import Sequence

from planners.rl.sb3 import TrainConfig, train


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    defaults = TrainConfig()
    p = argparse.ArgumentParser(prog="ga-drive-train", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--algorithm", choices=["ppo", "sac"], default=defaults.algorithm)
    p.add_argument("--timesteps", type=int, default=defaults.total_timesteps)
    p.add_argument("--n-envs", type=int, default=defaults.n_envs)
    p.add_argument("--vec-env", choices=["dummy", "subproc"], default=defaults.vec_env)
    p.add_argument("--scenarios", nargs="+", default=list(defaults.scenarios))
    p.add_argument("--v-ref-range", nargs=2, type=float, default=list(defaults.v_ref_range))
    p.add_argument("--action-mode", choices=["rate", "absolute"], default=defaults.action_mode)
    p.add_argument("--seed", type=int, default=defaults.seed)
    p.add_argument("--eval-freq", type=int, default=defaults.eval_freq)
    p.add_argument("--n-eval-episodes", type=int, default=defaults.n_eval_episodes)
    p.add_argument("--checkpoint-freq", type=int, default=defaults.checkpoint_freq)
    p.add_argument("--n-steps", type=int, default=defaults.n_steps, help="PPO rollout per env")
    p.add_argument("--out", default=defaults.out)
    p.add_argument("--quiet", action="store_true")
    args = p.parse_args(argv)
    command = "ga-drive-train " + shlex.join(sys.argv[1:] if argv is None else list(argv))
    try:
        cfg = TrainConfig(algorithm=args.algorithm, total_timesteps=args.timesteps,
                          n_envs=args.n_envs, vec_env=args.vec_env,
                          scenarios=tuple(args.scenarios), v_ref_range=tuple(args.v_ref_range),
                          action_mode=args.action_mode, seed=args.seed, eval_freq=args.eval_freq,
                          n_eval_episodes=args.n_eval_episodes,
                          checkpoint_freq=args.checkpoint_freq, n_steps=args.n_steps,
                          out=args.out, extra={"command": command})
    except ValueError as err:
        p.error(str(err))
    result = train(cfg, progress=not args.quiet)
    print(f"trained {result.timesteps} steps in {result.wall_time_s:.0f} s "
          f"({result.steps_per_s:.0f} steps/s); best model: {result.best_model}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
