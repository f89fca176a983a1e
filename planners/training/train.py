"""Train PPO or SAC (stable-baselines3) on the batched urban-lap env.

The training envs are one :class:`~planners.training.vec_env.Sb3BatchedEnv`: ``n_envs`` cars
stepped in one compiled call, no Dummy/SubprocVecEnv. Car i drives scenario
``scenarios[i % len(scenarios)]`` on friction ``mus[i % len(mus)]``, every episode from a
random start with random v_ref and obstacle placements (a curriculum over start states,
speeds and frictions). ``"course"`` is the training-only scenario with an obstacle every
55 m or so (``ga_drive_env/data/scenarios.json``), so that cars meet obstacles far more
often than on the paper's scenarios.

Periodic deterministic evaluation at v_ref = 8 m/s (lap, parked, traffic) keeps the best
model. Every saved model carries its action mode, observation settings and training record
inside the file (:mod:`planners.rl.model_file`).
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ga_drive_env.checks import check_bool, check_choice, check_int, check_real
from ga_drive_env.config import EnvConfig
from ga_drive_env.reward import REWARD_MODES
from ga_drive_env.scenarios import scenarios as shipped_scenarios
from planners.rl.model_file import ALGORITHMS, save_policy

EVAL_SCENARIOS = ("lap", "parked", "traffic")
"""Scenarios of the periodic evaluation, at ``EVAL_V_REF``."""
EVAL_V_REF = 8.0
"""Reference speed of the periodic evaluation [m/s]."""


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
    """Evaluate every this many steps [-]."""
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
    timesteps: int
    wall_time_s: float
    steps_per_s: float


def _record(cfg: TrainConfig, **more) -> dict:
    return {"config": asdict(cfg), **more}


def train(cfg: TrainConfig, progress: bool = True) -> TrainResult:
    """Train ``cfg.algorithm``; keeps the best model by periodic evaluation, writes curves.

    Writes into ``cfg.out``: ``best_model.zip`` and ``final_model.zip`` (metadata inside),
    ``evaluations.npz``, ``monitor/train.monitor.csv``, ``training.json``,
    ``learning_curve.png`` and, when tensorboard is installed, ``tensorboard/``.
    """
    import stable_baselines3 as sb3
    import torch
    from stable_baselines3.common.callbacks import BaseCallback, EvalCallback
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from planners.training.progress import TqdmCallback, plot_learning_curve
    from planners.training.vec_env import Sb3BatchedEnv

    torch.set_num_threads(1)  # small MLPs: more threads only add contention on 2 cores
    out = Path(cfg.out)
    (out / "monitor").mkdir(parents=True, exist_ok=True)
    env_config = EnvConfig(**{k: v for k, v in cfg.env_options().items()
                              if k in ("action_mode", "reward")})
    vec = Sb3BatchedEnv(cfg.n_envs, per_env=cfg.car_options(), **cfg.env_options())
    vec.seed(cfg.seed)
    vec = VecMonitor(vec, str(out / "monitor" / "train"), info_keywords=("termination",))
    eval_env = Sb3BatchedEnv(len(EVAL_SCENARIOS), per_env=[{"scenario": s}
                                                           for s in EVAL_SCENARIOS],
                             v_ref=EVAL_V_REF, action_mode=cfg.action_mode, reward=cfg.reward)
    eval_env = VecMonitor(eval_env)
    if cfg.normalize_reward:  # the eval env is wrapped too, unnormalised, for SB3's sync
        vec = VecNormalize(vec, norm_obs=False, norm_reward=True, gamma=cfg.gamma)
        eval_env = VecNormalize(eval_env, norm_obs=False, norm_reward=False, training=False)
    kwargs = {"learning_rate": cfg.learning_rate, "gamma": cfg.gamma,
              "batch_size": cfg.batch_size, "seed": cfg.seed, "device": "cpu", "verbose": 0,
              "policy_kwargs": {"net_arch": list(cfg.net_arch)}}
    if cfg.algorithm == "ppo":
        kwargs.update(n_steps=cfg.n_steps, n_epochs=cfg.n_epochs)
    try:
        import tensorboard  # noqa: F401

        kwargs["tensorboard_log"] = str(out / "tensorboard")
    except ImportError:
        pass
    algorithm = {"ppo": sb3.PPO, "sac": sb3.SAC}[cfg.algorithm]
    model = algorithm("MlpPolicy", vec, **kwargs)
    best = out / "best_model.zip"
    start = time.perf_counter()

    class SaveBest(BaseCallback):
        """Save the new best model with its metadata (SB3's own save has none)."""

        def _on_step(self) -> bool:
            save_policy(self.model, best, env_config, _record(
                cfg, timesteps=int(self.model.num_timesteps),
                wall_time_s=time.perf_counter() - start))
            return True

    callbacks = [
        EvalCallback(eval_env, callback_on_new_best=SaveBest(), log_path=str(out),
                     eval_freq=max(1, cfg.eval_freq // cfg.n_envs),
                     n_eval_episodes=len(EVAL_SCENARIOS), deterministic=True, verbose=0),
        TqdmCallback(cfg.total_timesteps, disable=not progress),
    ]
    model.learn(total_timesteps=cfg.total_timesteps, callback=callbacks,
                tb_log_name=cfg.algorithm)
    wall = time.perf_counter() - start
    steps = int(model.num_timesteps)
    timing = {"timesteps": steps, "wall_time_s": wall, "steps_per_s": steps / wall}
    final = save_policy(model, out / "final_model.zip", env_config, _record(cfg, **timing))
    if not best.exists():
        save_policy(model, best, env_config, _record(cfg, **timing))
    vec.close()
    eval_env.close()
    plot_learning_curve(out / "monitor", out / "evaluations.npz", out / "learning_curve.png")
    (out / "training.json").write_text(json.dumps(
        {**timing, "config": dataclasses.asdict(cfg)}, indent=2, default=str))
    return TrainResult(out=out, best_model=best, final_model=final, timesteps=steps,
                       wall_time_s=wall, steps_per_s=steps / wall)
