"""Train PPO or SAC (stable-baselines3) on the batched urban-lap env.

The training envs are one :class:`~planners.training.vec_env.Sb3BatchedEnv`: ``n_envs`` cars
stepped in one compiled call, no Dummy/SubprocVecEnv. Car i drives scenario
``scenarios[i % len(scenarios)]`` on friction ``mus[i % len(mus)]``, every episode from a
random start with random v_ref and obstacle placements (a curriculum over start states,
speeds and frictions). ``"course"`` is the training-only scenario with an obstacle every
55 m or so (``ga_drive_env/data/scenarios.json``), so that cars meet obstacles far more
often than on the paper's scenarios.

A periodic deterministic evaluation (``eval_scenarios`` at ``eval_v_ref``, one episode
each) keeps the best model. Every saved model carries its action mode, observation settings
and training record inside the file (:mod:`planners.rl.model_file`).

Interrupts and resuming: at every evaluation, on Ctrl-C and at the end the run writes its
checkpoint (:mod:`planners.training.checkpoint`) and ``training.json`` (``status``
running, interrupted or finished, ``timesteps``). Ctrl-C stops training at the next env
step (a second Ctrl-C at once); the steps since the last PPO update are not learnt from.
``train(cfg, resume=True)`` continues from the checkpoint: weights, optimizer state,
reward statistics, the step count and the evaluations so far are restored; the cars start
new episodes and every random stream (SB3, torch, numpy, the cars' resets) is seeded with
:func:`segment_seed` of (seed, checkpoint step). A resumed run is therefore deterministic
(the same checkpoint resumed twice trains the same model) but not bit-identical to the run
left uninterrupted, which would have gone on with its cars mid-episode, its partial rollout
and its random streams where they were.
"""

from __future__ import annotations

import json
import math
import shutil
import signal
import sys
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ga_drive_env.checks import check_bool, check_choice, check_int, check_real
from ga_drive_env.config import V_REF_MAX, EnvConfig
from ga_drive_env.reward import REWARD_MODES
from ga_drive_env.scenarios import scenarios as shipped_scenarios
from planners.rl.model_file import ALGORITHMS, save_policy
from planners.training.checkpoint import (
    FOLDER,
    MODEL,
    RECORD,
    load_checkpoint,
    replace_atomically,
    save_checkpoint,
)

OUTPUTS = ("best_model.zip", "final_model.zip", "evaluations.npz", RECORD,
           "learning_curve.png")
"""The files of a run, removed when a new run starts in an existing folder."""


@dataclass(frozen=True)
class TrainConfig:
    """One training run; every field is checked at construction (errors name it)."""

    algorithm: str = "ppo"
    """``"ppo"`` or ``"sac"``."""
    total_timesteps: int = 6_000_000
    """Environment steps to train for, all cars together [-]."""
    n_envs: int = 32
    """Cars of the batched env [-]."""
    scenarios: tuple[str, ...] = ("lap", "parked", "traffic", "course", "course", "parked",
                                  "lap", "traffic")
    """Scenario of each car, cycled: any shipped scenario, training-only ones included."""
    mus: tuple[float, ...] = (0.7, 0.7, 0.5, 0.7, 0.4)
    """Plant friction of each car, cycled [-]."""
    v_ref_range: tuple[float, float] = (4.0, 12.0)
    """v_ref drawn per episode [m/s]."""
    action_mode: str = "absolute"
    """Env action mode ([delta, tau] targets explore better than rates)."""
    reward: str = "shaped"
    """Env reward mode (see ``EnvConfig.reward``)."""
    normalize_reward: bool = True
    """Scale rewards by a running return std (VecNormalize; observations untouched)."""
    seed: int = 0
    """Seed of the cars and the agent."""
    eval_freq: int = 200_000
    """Evaluate every this many steps [-] (rounded down to a multiple of ``n_envs``)."""
    eval_scenarios: tuple[str, ...] = ("lap", "parked", "traffic")
    """Scenarios of the periodic deterministic evaluation, one episode each."""
    eval_v_ref: float = 8.0
    """Reference speed of the periodic evaluation [m/s]."""
    learning_rate: float = 3e-4
    """Adam step size [-]."""
    n_steps: int = 256
    """PPO rollout length per car [-] (a rollout is n_envs * n_steps steps)."""
    batch_size: int = 1024
    """Minibatch size [-]."""
    n_epochs: int = 10
    """PPO epochs per rollout [-]."""
    gamma: float = 0.99
    """Discount factor [-]."""
    net_arch: tuple[int, ...] = (128, 128)
    """Hidden layers of the policy and value networks [-]."""
    out: str = "results/train"
    """Output folder."""
    extra: dict = field(default_factory=dict, compare=False)
    """Free-form record kept in the model's metadata (e.g. the command line)."""

    def __post_init__(self) -> None:
        o = "TrainConfig"
        check_choice(o, "algorithm", self.algorithm, ALGORITHMS)
        check_int(o, "total_timesteps", self.total_timesteps, 1, 10**10)
        check_int(o, "n_envs", self.n_envs, 1, 4096)
        if not self.scenarios:
            raise ValueError(f"{o}.scenarios must name at least one scenario")
        for name in self.scenarios:
            check_choice(o, "scenarios", name, tuple(shipped_scenarios()))
        if not self.mus:
            raise ValueError(f"{o}.mus must hold at least one friction")
        for mu in self.mus:
            check_real(o, "mus", mu, 0.0, 2.0, low_open=True)
        if len(self.v_ref_range) != 2:
            raise ValueError(f"{o}.v_ref_range must be (low, high), got {self.v_ref_range!r}")
        EnvConfig(v_ref_range=tuple(self.v_ref_range))  # its range checks
        check_choice(o, "action_mode", self.action_mode, ("rate", "absolute"))
        check_choice(o, "reward", self.reward, REWARD_MODES)
        check_bool(o, "normalize_reward", self.normalize_reward)
        check_int(o, "seed", self.seed, 0, 2**32 - 1)
        check_int(o, "eval_freq", self.eval_freq, 1, 10**10)
        if not self.eval_scenarios:
            raise ValueError(f"{o}.eval_scenarios must name at least one scenario")
        for name in self.eval_scenarios:
            check_choice(o, "eval_scenarios", name, tuple(shipped_scenarios()))
        check_real(o, "eval_v_ref", self.eval_v_ref, 0.0, V_REF_MAX)
        check_real(o, "learning_rate", self.learning_rate, 0.0, 1.0, low_open=True)
        check_int(o, "n_steps", self.n_steps, 2, 10**6)
        check_int(o, "batch_size", self.batch_size, 2, 10**7)
        check_int(o, "n_epochs", self.n_epochs, 1, 1000)
        check_real(o, "gamma", self.gamma, 0.0, 1.0, low_open=True)
        if not self.net_arch:
            raise ValueError(f"{o}.net_arch must list at least one layer")
        for n in self.net_arch:
            check_int(o, "net_arch", n, 1, 4096)

    def car_options(self) -> list[dict]:
        """Per-car env options of the batched training env."""
        return [{"scenario": self.scenarios[i % len(self.scenarios)],
                 "mu": self.mus[i % len(self.mus)]} for i in range(self.n_envs)]

    def env_options(self) -> dict:
        """Options shared by every training car."""
        return {"randomize": True, "v_ref_range": tuple(self.v_ref_range),
                "action_mode": self.action_mode, "reward": self.reward}


@dataclass(frozen=True)
class TrainResult:
    """Where a training run wrote its files and what it cost."""

    out: Path
    best_model: Path
    final_model: Path
    """The finished run's final model; an interrupted run's checkpoint model."""
    timesteps: int
    wall_time_s: float
    steps_per_s: float
    interrupted: bool = False
    """Ctrl-C stopped the run before ``total_timesteps``; its checkpoint is written."""


def _record(cfg: TrainConfig, **more) -> dict:
    return {"config": asdict(cfg), **more}


def steps_per_collect(cfg: TrainConfig) -> int:
    """Env steps between two points where SB3 checks the step budget [-].

    PPO collects whole rollouts of ``n_envs * n_steps`` steps, SAC one step of every car,
    so a run ends at the first such multiple (from its start) at or past the target.
    """
    return cfg.n_envs * (cfg.n_steps if cfg.algorithm == "ppo" else 1)


def final_step(cfg: TrainConfig, start: int = 0) -> int:
    """The env step a run started (or resumed) at ``start`` ends at [-]."""
    chunk = steps_per_collect(cfg)
    return start + math.ceil(max(0, cfg.total_timesteps - start) / chunk) * chunk


def eval_interval(cfg: TrainConfig) -> int:
    """Env steps between two evaluations [-]: ``eval_freq`` in whole steps of all cars."""
    return max(1, cfg.eval_freq // cfg.n_envs) * cfg.n_envs


def evaluation_steps(cfg: TrainConfig, start: int = 0) -> list[int]:
    """The env steps after ``start`` at which the run evaluates its policy [-]."""
    every = eval_interval(cfg)
    return list(range((start // every + 1) * every, final_step(cfg, start) + 1, every))


def evaluation_schedule(cfg: TrainConfig, start: int = 0) -> str:
    """One line saying how many evaluations the run (from ``start``) gets, and at which steps.

    A run with at most one says so plainly: its best model is then that one evaluation's
    (or, with none, the final model) and its learning curve has one point or none.
    """
    steps = evaluation_steps(cfg, start)
    end = final_step(cfg, start)
    where = ", ".join(map(str, steps[:4])) + (", ..." if len(steps) > 4 else "")
    if len(steps) > 1:
        return (f"{len(steps)} evaluations every {eval_interval(cfg)} steps until step {end} "
                f"(at {where})")
    what = (f"only 1 evaluation (at step {where})" if steps else
            "no evaluation (the best model is the final one)")
    return (f"this run of {end - start} steps to step {end} gets {what}, every "
            f"{eval_interval(cfg)} steps; a lower --eval-freq gives a learning curve")


def segment_seed(seed: int, start: int) -> int:
    """The seed of a run's segment starting at env step ``start``: ``seed`` itself at 0.

    A resumed segment draws fresh streams (not the run's first ones again) that depend
    only on the run's seed and the checkpoint's step.
    """
    if start == 0:
        return seed
    return int(np.random.SeedSequence([seed, start]).generate_state(1)[0])


def read_record(run: Path) -> dict:
    """A run's ``training.json``; ValueError naming the file when it is missing or bad."""
    path = Path(run) / RECORD
    try:
        record = json.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(f"{path} does not exist: not a training run's folder") from None
    except json.JSONDecodeError as err:
        raise ValueError(f"{path} is not valid JSON ({err})") from None
    if not isinstance(record, dict) or not isinstance(record.get("config"), dict):
        raise ValueError(f"{path} holds no run config")
    return record


def resume_config(run: Path) -> tuple[TrainConfig, int]:
    """The config of the run in ``run`` and its checkpoint's step, for :func:`train` to resume.

    Raises:
        ValueError: naming the file, without a record or a checkpoint, or for a SAC run
            (its replay buffer is not in the checkpoint).
    """
    record = read_record(run)
    stored = {k: tuple(v) if isinstance(v, list) else v for k, v in record["config"].items()}
    try:
        cfg = TrainConfig(**{**stored, "out": str(run)})
    except (TypeError, ValueError) as err:  # a field this version does not know, or checks
        raise ValueError(f"{Path(run) / RECORD}: its config is not a valid TrainConfig "
                         f"({err})") from None
    if cfg.algorithm != "ppo":
        raise ValueError(f"{run}: --resume continues PPO runs only (a {cfg.algorithm} run's "
                         "replay buffer is not in its checkpoint)")
    if record.get("checkpoint") is None or not (Path(run) / FOLDER / MODEL).is_file():
        raise ValueError(f"{run} has no checkpoint to resume from (status "
                         f"{record.get('status', 'unknown')!r})")
    return cfg, int(record["timesteps"])


class _CtrlC:
    """While active, Ctrl-C (SIGINT) asks training to stop; a second one interrupts at once.

    Only in the main thread, and only where Python's own handler is in place (the pool's
    workers ignore SIGINT: their parent handles it).
    """

    def __init__(self) -> None:
        self.requested = False
        self._previous = None

    def _ask(self, signum, frame) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

    def __enter__(self) -> _CtrlC:
        if (threading.current_thread() is threading.main_thread()
                and signal.getsignal(signal.SIGINT) is signal.default_int_handler):
            self._previous = signal.signal(signal.SIGINT, self._ask)
        return self

    def __exit__(self, *exc) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)


def _clear_outputs(out: Path) -> None:
    """Remove an earlier run's files from ``out`` (an ``--overwrite`` of its folder)."""
    for name in OUTPUTS:
        (out / name).unlink(missing_ok=True)
    for monitor in (out / "monitor").glob("*.monitor.csv"):
        monitor.unlink()
    shutil.rmtree(out / FOLDER, ignore_errors=True)


def _model_and_envs(cfg: TrainConfig, start: int, seed: int):
    """``(model, training env, evaluation env, VecNormalize or None)`` of a run's segment.

    The cars are seeded with ``seed``, their step count starts at ``start``; the training
    monitor writes ``monitor/`` :func:`~planners.training.progress.monitor_name` ``(start)``.
    """
    import stable_baselines3 as sb3
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from planners.training.progress import monitor_name
    from planners.training.vec_env import Sb3BatchedEnv

    out = Path(cfg.out)
    (out / "monitor").mkdir(parents=True, exist_ok=True)
    cars = Sb3BatchedEnv(cfg.n_envs, per_env=cfg.car_options(), **cfg.env_options())
    cars.seed(seed)
    cars.env_steps = start
    vec = VecMonitor(cars, str(out / "monitor" / monitor_name(start)),
                     info_keywords=("termination", "env_steps"))
    eval_env = Sb3BatchedEnv(len(cfg.eval_scenarios),
                             per_env=[{"scenario": s} for s in cfg.eval_scenarios],
                             v_ref=cfg.eval_v_ref, action_mode=cfg.action_mode,
                             reward=cfg.reward)
    eval_env = VecMonitor(eval_env)
    normalization = None
    if cfg.normalize_reward:  # the eval env is wrapped too, unnormalised, for SB3's sync
        vec = normalization = VecNormalize(vec, norm_obs=False, norm_reward=True,
                                           gamma=cfg.gamma)
        eval_env = VecNormalize(eval_env, norm_obs=False, norm_reward=False, training=False)
    kwargs = {"learning_rate": cfg.learning_rate, "gamma": cfg.gamma,
              "batch_size": cfg.batch_size, "seed": seed, "device": "cpu", "verbose": 0,
              "policy_kwargs": {"net_arch": list(cfg.net_arch)}}
    if cfg.algorithm == "ppo":
        kwargs.update(n_steps=cfg.n_steps, n_epochs=cfg.n_epochs)
    try:
        import tensorboard  # noqa: F401

        kwargs["tensorboard_log"] = str(out / "tensorboard")
    except ImportError:
        pass
    algorithm = {"ppo": sb3.PPO, "sac": sb3.SAC}[cfg.algorithm]
    return algorithm("MlpPolicy", vec, **kwargs), vec, eval_env, normalization


def train(cfg: TrainConfig, progress: bool = True, resume: bool = False) -> TrainResult:
    """Train ``cfg.algorithm``; keeps the best model by periodic evaluation, writes curves.

    Writes into ``cfg.out``: ``best_model.zip`` and ``final_model.zip`` (metadata inside),
    ``checkpoint/``, ``evaluations.npz``, ``monitor/*.monitor.csv``, ``training.json``,
    ``learning_curve.png`` and, when tensorboard is installed, ``tensorboard/``. With
    ``progress``, a bar and one line per evaluation on stderr.

    Args:
        cfg: the run.
        progress: show the bar and the evaluation lines.
        resume: continue the run in ``cfg.out`` from its checkpoint (see the module).

    Returns:
        The run's files and timing; ``interrupted`` when Ctrl-C stopped it (its checkpoint
        and ``training.json`` are written, ``final_model.zip`` is not).
    """
    import torch
    from stable_baselines3.common.callbacks import BaseCallback
    from tqdm.auto import tqdm

    from planners.training.progress import (
        Evaluation,
        TqdmCallback,
        evaluation_label,
        evaluation_line,
        plot_learning_curve,
    )

    torch.set_num_threads(1)  # small MLPs: more threads only add contention on 2 cores
    out = Path(cfg.out)
    record = read_record(out) if resume else {}
    start = int(record.get("timesteps", 0))
    if not resume:
        _clear_outputs(out)
    seed = segment_seed(cfg.seed, start)
    segments = [*record.get("segments", []), {"from_step": start, "seed": seed}]
    env_config = EnvConfig(**{k: v for k, v in cfg.env_options().items()
                              if k in ("action_mode", "reward")})
    model, vec, eval_env, normalization = _model_and_envs(cfg, start, seed)
    if resume:
        saved = load_checkpoint(model, out, normalization).get("timesteps")
        if saved != start:
            raise ValueError(f"{out}: the checkpoint is of step {saved}, {RECORD} says {start}")
        model.num_timesteps = start
    best = out / "best_model.zip"
    wall_before = float(record.get("wall_time_s", 0.0))
    clock = time.perf_counter()

    def timing() -> dict:
        wall = wall_before + time.perf_counter() - clock
        steps = int(model.num_timesteps)
        return {"timesteps": steps, "wall_time_s": wall, "steps_per_s": steps / wall}

    def write_record(status: str, checkpoint: Path | None) -> None:
        text = json.dumps(
            {"status": status, **timing(), "target_timesteps": cfg.total_timesteps,
             "evaluations": len(evaluation.evaluations_timesteps),
             "checkpoint": None if checkpoint is None else str(checkpoint.relative_to(out)),
             "segments": segments, "config": asdict(cfg)}, indent=2, default=str)
        replace_atomically(out / RECORD, lambda path: path.write_text(text))

    def checkpoint(status: str) -> Path:
        path = save_checkpoint(model, out, env_config, _record(cfg, **timing()), normalization)
        write_record(status, path)
        return path

    class SaveBest(BaseCallback):
        """Save the new best model with its metadata (SB3's own save has none)."""

        def _on_step(self) -> bool:
            save_policy(self.model, best, env_config, _record(cfg, **timing()))
            return True

    class AfterEvaluation(BaseCallback):
        """Print the evaluation's line, write the checkpoint and the record."""

        def _on_step(self) -> bool:
            if progress:
                tqdm.write(evaluation_line(self.parent, label), file=sys.stderr)
            checkpoint("running")
            return True

    class StopOnCtrlC(BaseCallback):
        """End training at the next env step once Ctrl-C asked for it."""

        def _on_step(self) -> bool:
            return not ctrl_c.requested

    label = evaluation_label(cfg.eval_scenarios, cfg.eval_v_ref)
    evaluation = Evaluation(eval_env, out, cfg.n_envs, eval_interval(cfg), start,
                            on_new_best=SaveBest(), after=AfterEvaluation())
    bar = TqdmCallback(final_step(cfg, start), start, disable=not progress)
    with _CtrlC() as ctrl_c:
        write_record("running", None if start == 0 else out / FOLDER / MODEL)
        try:
            model.learn(total_timesteps=cfg.total_timesteps - start,
                        callback=[evaluation, bar, StopOnCtrlC()], tb_log_name=cfg.algorithm,
                        reset_num_timesteps=not resume)
            interrupted = ctrl_c.requested
        except KeyboardInterrupt:  # a second Ctrl-C, or one outside the main thread
            interrupted = True
        finally:
            bar.close()
        if interrupted:
            final = checkpoint("interrupted")
        else:
            final = save_policy(model, out / "final_model.zip", env_config,
                                _record(cfg, **timing()))
            checkpoint("finished")
        if not best.exists() and not interrupted:
            save_policy(model, best, env_config, _record(cfg, **timing()))
        vec.close()
        eval_env.close()
        plot_learning_curve(out)
    done = timing()
    return TrainResult(out=out, best_model=best if best.exists() else final, final_model=final,
                       timesteps=done["timesteps"], wall_time_s=done["wall_time_s"],
                       steps_per_s=done["steps_per_s"], interrupted=interrupted)
