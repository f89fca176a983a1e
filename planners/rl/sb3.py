"""Stable-baselines3 policies: train PPO/SAC on the urban lap, wrap a trained model as a Policy.

SB3 and torch are the optional ``rl`` extra and are imported lazily, so the rest of the
package never needs them. ``Sb3Policy`` calls ``model.predict(obs, deterministic=True)`` and
ignores ``info``: the RL policy only sees the normalised observation.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from importlib import resources
from pathlib import Path

import gymnasium as gym
import numpy as np

from ga_drive_env import ENV_ID
from ga_drive_env.action import MODE_ABSOLUTE, action_for_rates, input_rates, rate_scale
from ga_drive_env.info import StepInfo
from ga_drive_env.state import IX_DELTA, IX_TAU
from planners.context import PolicyContext

ALGORITHMS = ("ppo", "sac")
SHIPPED_MODEL = "rl/data/ppo_urban_lap/model.zip"
"""The trained PPO policy that ships with the package (relative to ``planners``)."""


def shipped_model_path() -> Path:
    """Path of the shipped PPO model (see ``planners/rl/data/ppo_urban_lap/README.md``)."""
    return Path(str(resources.files("planners").joinpath(SHIPPED_MODEL)))


def _algorithm_class(name: str):
    if name not in ALGORITHMS:
        raise ValueError(f"algorithm must be one of {ALGORITHMS}, got {name!r}")
    try:
        import stable_baselines3 as sb3
    except ImportError as err:
        raise ImportError("RL policies need the 'rl' extra: pip install torch==2.13.0 && "
                          "pip install -e '.[rl]'") from err
    return {"ppo": sb3.PPO, "sac": sb3.SAC}[name]


class Sb3Policy:
    """A loaded SB3 model behind the :class:`planners.base.Policy` protocol.

    A model trained with ``action_mode="absolute"`` (the training default: [delta, tau]
    targets explore far better than rates) drives an env in any mode: its targets are turned
    into the rates that the env's absolute mode would apply, then into the env's action.
    """

    def __init__(self, model, context: PolicyContext, trained_mode: str = "rate") -> None:
        self.model = model
        self.context = context
        self.trained_mode = trained_mode

    @classmethod
    def load(cls, path: str | Path, context: PolicyContext, algorithm: str = "ppo"
             ) -> Sb3Policy:
        """Load ``path`` (an SB3 ``.zip``); ValueError naming the path if it does not exist.

        The action mode it was trained in is read from ``config.json`` beside the zip
        (written by :func:`train`); without one, ``"rate"`` is assumed.
        """
        path = Path(path)
        if not path.is_file():
            raise ValueError(f"policy model file {str(path)!r} does not exist")
        config = path.parent / "config.json"
        mode = json.loads(config.read_text()).get("action_mode", "rate") \
            if config.exists() else "rate"
        return cls(_algorithm_class(algorithm).load(path, device="cpu"), context, mode)

    def reset(self, *, seed: int | None = None) -> None:
        """Deterministic actions need no state; ``seed`` is unused."""

    def act(self, obs: np.ndarray, info: StepInfo) -> np.ndarray:
        """The model's deterministic action in the env's mode, inside the action box."""
        action, _ = self.model.predict(obs, deterministic=True)
        action = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        ctx = self.context
        if self.trained_mode == ctx.action_mode:
            return action.astype(np.float32)
        veh, x = ctx.vehicle, info["state"]
        if self.trained_mode == "absolute":
            u = np.empty(2)
            input_rates(action[0], action[1], MODE_ABSOLUTE, x[IX_DELTA], x[IX_TAU], ctx.dt,
                        veh.kernel(), u)
        else:
            u = action * rate_scale(veh)
        return action_for_rates(u, x, ctx.action_mode, ctx.dt, veh).astype(np.float32)


@dataclass(frozen=True)
class TrainConfig:
    """Training run of an SB3 agent on ``GaDrive/UrbanLap-v0``."""

    algorithm: str = "ppo"
    """``"ppo"`` or ``"sac"``."""
    total_timesteps: int = 1_000_000
    """Environment steps to train for [-]."""
    n_envs: int = 4
    """Parallel envs; each i-th env runs ``scenarios[i % len(scenarios)]``."""
    vec_env: str = "dummy"
    """``"dummy"`` (one process; faster on 2 cores, SPEC §10) or ``"subproc"``."""
    scenarios: tuple[str, ...] = ("lap", "parked", "traffic", "lap")
    """Scenario mix across the envs."""
    v_ref_range: tuple[float, float] = (3.0, 10.0)
    """v_ref drawn per episode [m/s]."""
    randomize: bool = True
    """Random start, offset, speed and obstacle placements per episode."""
    action_mode: str = "absolute"
    """Env action mode while training; ``Sb3Policy`` converts for any env mode."""
    normalize_reward: bool = True
    """Scale rewards by a running return std (VecNormalize, observations untouched)."""
    seed: int = 0
    """Seed of the envs and the agent."""
    eval_freq: int = 25_000
    """Evaluate (lap at 8 m/s, deterministic) every this many total steps."""
    n_eval_episodes: int = 2
    """Episodes per evaluation."""
    checkpoint_freq: int = 100_000
    """Save a checkpoint every this many total steps."""
    learning_rate: float = 3e-4
    """Adam step size."""
    n_steps: int = 1024
    """PPO rollout length per env."""
    batch_size: int = 256
    """Minibatch size."""
    gamma: float = 0.99
    """Discount factor."""
    net_arch: tuple[int, ...] = (128, 128)
    """Hidden layers of policy and value networks."""
    out: str = "results/train"
    """Output folder."""
    extra: dict = field(default_factory=dict, compare=False)
    """Free-form metadata written to config.json (e.g. the command line)."""

    def __post_init__(self) -> None:
        if self.algorithm not in ALGORITHMS:
            raise ValueError(f"TrainConfig.algorithm must be one of {ALGORITHMS}, "
                             f"got {self.algorithm!r}")
        if self.action_mode not in ("rate", "absolute"):
            raise ValueError(f"TrainConfig.action_mode must be 'rate' or 'absolute', "
                             f"got {self.action_mode!r}")
        if self.vec_env not in ("dummy", "subproc"):
            raise ValueError(f"TrainConfig.vec_env must be 'dummy' or 'subproc', "
                             f"got {self.vec_env!r}")
        for name in ("total_timesteps", "n_envs", "eval_freq", "n_eval_episodes",
                     "checkpoint_freq", "n_steps", "batch_size"):
            if getattr(self, name) < 1:
                raise ValueError(f"TrainConfig.{name} must be >= 1, got {getattr(self, name)}")


def make_training_env(cfg: TrainConfig, rank: int, monitor_dir: Path | None = None):
    """The ``rank``-th training env: its scenario of the mix, randomised, monitored."""
    from stable_baselines3.common.monitor import Monitor

    env = gym.make(ENV_ID, scenario=cfg.scenarios[rank % len(cfg.scenarios)],
                   randomize=cfg.randomize, v_ref_range=cfg.v_ref_range,
                   action_mode=cfg.action_mode)
    filename = None if monitor_dir is None else str(monitor_dir / f"env{rank}")
    env = Monitor(env, filename)
    env.reset(seed=cfg.seed + rank)
    env.action_space.seed(cfg.seed + rank)
    return env


class _EnvFactory:
    """Picklable env constructor for SubprocVecEnv."""

    def __init__(self, cfg: TrainConfig, rank: int, monitor_dir: Path) -> None:
        self.cfg, self.rank, self.monitor_dir = cfg, rank, monitor_dir

    def __call__(self):
        return make_training_env(self.cfg, self.rank, self.monitor_dir)


@dataclass(frozen=True)
class TrainResult:
    """Where a training run wrote its files and what it cost."""

    out: Path
    best_model: Path
    final_model: Path
    timesteps: int
    wall_time_s: float
    steps_per_s: float


def train(cfg: TrainConfig, progress: bool = True) -> TrainResult:
    """Train ``cfg.algorithm``; keeps the best model by periodic evaluation, writes curves."""
    import torch
    from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

    from planners.rl.progress import TqdmCallback, plot_learning_curve

    torch.set_num_threads(1)  # small MLPs: threads only add contention on 2 cores
    out = Path(cfg.out)
    monitor_dir = out / "monitor"
    monitor_dir.mkdir(parents=True, exist_ok=True)
    factories = [_EnvFactory(cfg, i, monitor_dir) for i in range(cfg.n_envs)]
    vec = (SubprocVecEnv(factories) if cfg.vec_env == "subproc" else DummyVecEnv(factories))
    vec.seed(cfg.seed)
    eval_env = DummyVecEnv([lambda: Monitor(gym.make(ENV_ID, scenario="lap", v_ref=8.0,
                                                     action_mode=cfg.action_mode))])
    if cfg.normalize_reward:  # the eval env is wrapped too, unnormalised, for SB3's sync
        vec = VecNormalize(vec, norm_obs=False, norm_reward=True, gamma=cfg.gamma)
        eval_env = VecNormalize(eval_env, norm_obs=False, norm_reward=False, training=False)
    algo = _algorithm_class(cfg.algorithm)
    kwargs = {"learning_rate": cfg.learning_rate, "gamma": cfg.gamma,
              "batch_size": cfg.batch_size, "seed": cfg.seed, "device": "cpu", "verbose": 0,
              "policy_kwargs": {"net_arch": list(cfg.net_arch)}}
    if cfg.algorithm == "ppo":
        kwargs["n_steps"] = cfg.n_steps
    try:
        import tensorboard  # noqa: F401

        kwargs["tensorboard_log"] = str(out / "tensorboard")
    except ImportError:
        pass
    model = algo("MlpPolicy", vec, **kwargs)
    per_env = max(1, cfg.eval_freq // cfg.n_envs)
    callbacks = [
        EvalCallback(eval_env, best_model_save_path=str(out), log_path=str(out),
                     eval_freq=per_env, n_eval_episodes=cfg.n_eval_episodes,
                     deterministic=True, verbose=0),
        CheckpointCallback(max(1, cfg.checkpoint_freq // cfg.n_envs), str(out / "checkpoints"),
                           name_prefix=cfg.algorithm),
        TqdmCallback(cfg.total_timesteps, disable=not progress),
    ]
    (out / "config.json").write_text(json.dumps(asdict(cfg), indent=2))
    start = time.perf_counter()
    model.learn(total_timesteps=cfg.total_timesteps, callback=callbacks)
    wall = time.perf_counter() - start
    final = out / "final_model.zip"
    model.save(final)
    vec.close()
    best = out / "best_model.zip"
    if not best.exists():
        model.save(best)
    result = TrainResult(out=out, best_model=best, final_model=final,
                         timesteps=int(model.num_timesteps), wall_time_s=wall,
                         steps_per_s=model.num_timesteps / wall)
    plot_learning_curve(monitor_dir, out / "evaluations.npz", out / "learning_curve.png")
    (out / "training.json").write_text(json.dumps(
        {"timesteps": result.timesteps, "wall_time_s": wall, "steps_per_s": result.steps_per_s},
        indent=2))
    return result
