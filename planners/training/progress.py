"""Training progress for :func:`planners.training.train.train`: the bar, evaluations, curves.

Imported only while training (it needs stable-baselines3 at import time).
"""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback
from tqdm.auto import tqdm

from planners.training.checkpoint import RECORD

_RESUMED_MONITOR = re.compile(r"train-from(\d+)\.monitor\.csv")


class TqdmCallback(BaseCallback):
    """A progress bar over environment steps (SB3's own bar needs ``rich``).

    Args:
        total: the step the run ends at (:func:`~planners.training.train.final_step`).
        initial: the steps already done (a resumed run).
        disable: no bar.
    """

    def __init__(self, total: int, initial: int = 0, disable: bool = False) -> None:
        super().__init__()
        self._total = total
        self._initial = initial
        self._disable = disable
        self._bar = None

    def _on_training_start(self) -> None:
        self._bar = tqdm(total=self._total, initial=self._initial, unit="step",
                         desc="training", disable=self._disable)

    def _on_step(self) -> bool:
        self._bar.update(self.model.num_timesteps - self._bar.n)
        return True

    def _on_training_end(self) -> None:
        self.close()

    def close(self) -> None:
        """Close the bar (again: a no-op), so that what follows starts on its own line."""
        if self._bar is not None:
            self._bar.close()


class Evaluation(EvalCallback):
    """SB3's periodic deterministic evaluation, on the run's absolute step count.

    Args:
        eval_env: one car per evaluation episode.
        run: the run's folder (``evaluations.npz`` is written there).
        n_envs: cars of the training env.
        every: env steps between evaluations, a multiple of ``n_envs``.
        start: the step the run (re)starts at. A resumed run keeps the evaluations up to
            its checkpoint (from ``evaluations.npz``) and their best mean return, and
            evaluates at the same steps as the uninterrupted run would.
        on_new_best, after: called on a new best mean return, after every evaluation.
    """

    def __init__(self, eval_env, run: Path, n_envs: int, every: int, start: int,
                 on_new_best: BaseCallback, after: BaseCallback) -> None:
        super().__init__(eval_env, callback_on_new_best=on_new_best, callback_after_eval=after,
                         log_path=str(run), eval_freq=every // n_envs,
                         n_eval_episodes=eval_env.num_envs, deterministic=True, verbose=0)
        self.n_calls = start // n_envs  # the run's env steps are always whole car steps
        saved = run / "evaluations.npz"
        if start and saved.exists():
            data = np.load(saved)
            kept = data["timesteps"] <= start
            self.evaluations_timesteps = data["timesteps"][kept].tolist()
            self.evaluations_results = data["results"][kept].tolist()
            self.evaluations_length = data["ep_lengths"][kept].tolist()
            if "successes" in data:
                self.evaluations_successes = data["successes"][kept].tolist()
            if self.evaluations_results:
                self.best_mean_reward = float(np.max(np.mean(self.evaluations_results,
                                                             axis=1)))


def evaluation_label(scenarios, v_ref: float) -> str:
    """What an evaluation averages, e.g. ``lap, parked, traffic at 8 m/s``."""
    return f"{', '.join(scenarios)} at {v_ref:g} m/s"


def evaluation_line(evaluation: EvalCallback, label: str) -> str:
    """One line of the evaluation just run: step, mean return of ``label``, laps completed."""
    returns = evaluation.evaluations_results[-1]
    line = (f"evaluation at step {evaluation.evaluations_timesteps[-1]}: mean return "
            f"{np.mean(returns):.1f} of {label}")
    if len(evaluation.evaluations_successes) == len(evaluation.evaluations_results):
        line += (f", {int(np.sum(evaluation.evaluations_successes[-1]))}/{len(returns)} "
                 "laps completed")
    return line + (" (new best)" if np.mean(returns) >= evaluation.best_mean_reward else "")


def monitor_name(start: int) -> str:
    """The training monitor's file name (before ``.monitor.csv``) of a segment from ``start``."""
    return "train" if start == 0 else f"train-from{start}"


def read_monitor(monitor_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    """(env steps at its end [-], return) of every finished training episode, in step order.

    A resumed run's segments each have their file; a segment's episodes past the step the
    next segment resumed from (run after that checkpoint, then lost) are left out.
    """
    segments = []
    for path in (monitor_dir).glob("train*.monitor.csv"):
        match = _RESUMED_MONITOR.fullmatch(path.name)
        segments.append((int(match.group(1)) if match else 0, path))
    segments.sort()
    steps, returns = [], []
    for k, (_, path) in enumerate(segments):
        until = segments[k + 1][0] if k + 1 < len(segments) else np.inf
        with path.open() as fh:
            next(fh)  # the JSON header line SB3's Monitor writes
            for row in csv.DictReader(fh):
                if int(row["env_steps"]) <= until:
                    steps.append(int(row["env_steps"]))
                    returns.append(float(row["r"]))
    order = np.argsort(steps, kind="stable")
    return np.asarray(steps, dtype=np.int64)[order], np.asarray(returns)[order]


def learning_curve_figure(run: Path):
    """Training returns (moving mean) and the periodic evaluations against env steps.

    One x axis, environment steps of all cars, from 0 to the run's steps; the y values are
    episode returns of the run's reward, not normalised.
    """
    from matplotlib.figure import Figure

    run = Path(run)
    record = json.loads((run / RECORD).read_text())
    cfg = record["config"]
    fig = Figure(figsize=(8, 4), dpi=110)
    ax = fig.add_subplot()
    steps, returns = read_monitor(run / "monitor")
    if returns.size:
        window = max(1, returns.size // 50)
        smooth = np.convolve(returns, np.ones(window) / window, mode="valid")
        low, high = cfg["v_ref_range"]
        ax.plot(steps[window - 1:], smooth, color="#1f77b4",
                label=f"training episodes (random starts, v_ref {low:g}-{high:g} m/s), "
                      f"moving mean of {window}")
    evaluations = run / "evaluations.npz"
    if evaluations.exists():
        data = np.load(evaluations)
        ax.plot(data["timesteps"], data["results"].mean(axis=1), "o-", color="#d62728",
                label="deterministic evaluation, mean of "
                      + evaluation_label(cfg["eval_scenarios"], cfg["eval_v_ref"]))
    ax.set_xlim(0, max(1, record["timesteps"]))
    ax.set_xlabel("environment steps (all cars)")
    ax.set_ylabel(f"episode return ({cfg['reward']} reward, not normalised)")
    ax.set_title(f"{cfg['algorithm'].upper()} seed {cfg['seed']}, {record['status']} at "
                 f"{record['timesteps']} of {record['target_timesteps']} steps", fontsize=9)
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best", fontsize=8)
    return fig


def plot_learning_curve(run: Path) -> Path:
    """Write ``run/learning_curve.png`` (:func:`learning_curve_figure`)."""
    out = Path(run) / "learning_curve.png"
    learning_curve_figure(run).savefig(out, bbox_inches="tight")
    return out


def plot_seed_curves(runs: list[Path], out: Path) -> Path:
    """Periodic evaluation return against steps: mean over runs and the min-max band."""
    from matplotlib.figure import Figure

    runs = [run for run in runs if (run / "evaluations.npz").exists()]
    curves = [np.load(run / "evaluations.npz") for run in runs]
    fig = Figure(figsize=(8, 4), dpi=110)
    ax = fig.add_subplot()
    if curves:
        n = min(len(c["timesteps"]) for c in curves)
        steps = curves[0]["timesteps"][:n]
        returns = np.array([c["results"][:n].mean(axis=1) for c in curves])
        ax.fill_between(steps, returns.min(axis=0), returns.max(axis=0), color="#1f77b4",
                        alpha=0.25, label=f"min-max of {len(curves)} seeds")
        ax.plot(steps, returns.mean(axis=0), color="#1f77b4", label="mean over seeds")
        cfg = json.loads((runs[0] / RECORD).read_text())["config"]
        ax.set_ylabel("mean evaluation return ("
                      + evaluation_label(cfg["eval_scenarios"], cfg["eval_v_ref"]) + ")")
    ax.set_xlabel("environment steps (all cars)")
    ax.set_title("Deterministic evaluation during training")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    fig.savefig(out, bbox_inches="tight")
    return out
