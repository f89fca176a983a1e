"""Training progress for :func:`planners.training.train.train`: a tqdm bar, learning curves.

Imported only while training (it needs stable-baselines3 at import time).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from tqdm.auto import tqdm


class TqdmCallback(BaseCallback):
    """A progress bar over environment steps (SB3's own bar needs ``rich``)."""

    def __init__(self, total: int, disable: bool = False) -> None:
        super().__init__()
        self._total = total
        self._disable = disable
        self._bar = None

    def _on_training_start(self) -> None:
        self._bar = tqdm(total=self._total, unit="step", desc="training",
                         disable=self._disable)

    def _on_step(self) -> bool:
        self._bar.update(self.model.num_timesteps - self._bar.n)
        return True

    def _on_training_end(self) -> None:
        self._bar.close()


def read_monitor(monitor_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    """(wall time [s], episode return) of every finished episode, all envs, in time order."""
    times, returns = [], []
    for path in sorted(monitor_dir.glob("*.monitor.csv")):
        with path.open() as fh:
            next(fh)  # the JSON header line SB3's Monitor writes
            for row in csv.DictReader(fh):
                times.append(float(row["t"]))
                returns.append(float(row["r"]))
    order = np.argsort(times)
    return np.asarray(times)[order], np.asarray(returns)[order]


def plot_learning_curve(monitor_dir: Path, evaluations: Path, out: Path) -> Path:
    """Training returns (moving mean) and periodic deterministic evaluations vs steps."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 4), dpi=110)
    ax = fig.add_subplot()
    _, returns = read_monitor(monitor_dir)
    if returns.size:
        window = max(1, returns.size // 50)
        smooth = np.convolve(returns, np.ones(window) / window, mode="valid")
        ax.plot(np.arange(smooth.size) + window, smooth, color="#1f77b4",
                label=f"training return (mean of {window})")
        ax.set_xlabel("training episode")
    if evaluations.exists():
        data = np.load(evaluations)
        twin = ax.twiny()
        twin.plot(data["timesteps"], data["results"].mean(axis=1), "o-", color="#d62728",
                  label="evaluation: lap at 8 m/s")
        twin.set_xlabel("environment steps")
        twin.legend(loc="lower right", fontsize=8)
    ax.set_ylabel("episode return")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    fig.savefig(out, bbox_inches="tight")
    return out


def plot_seed_curves(runs: list[Path], out: Path) -> Path:
    """Periodic evaluation return against steps: mean over runs and the min-max band."""
    from matplotlib.figure import Figure

    curves = [np.load(run / "evaluations.npz") for run in runs
              if (run / "evaluations.npz").exists()]
    fig = Figure(figsize=(8, 4), dpi=110)
    ax = fig.add_subplot()
    if curves:
        n = min(len(c["timesteps"]) for c in curves)
        steps = curves[0]["timesteps"][:n]
        returns = np.array([c["results"][:n].mean(axis=1) for c in curves])
        ax.fill_between(steps, returns.min(axis=0), returns.max(axis=0), color="#1f77b4",
                        alpha=0.25, label=f"min-max of {len(curves)} seeds")
        ax.plot(steps, returns.mean(axis=0), color="#1f77b4", label="mean over seeds")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("evaluation return (lap, parked, traffic at 8 m/s)")
    ax.set_title("Deterministic evaluation during training")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    fig.savefig(out, bbox_inches="tight")
    return out
