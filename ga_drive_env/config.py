"""EnvConfig: every option of ``GaDrive/UrbanLap-v0``, validated once at construction."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

from ga_drive_env.action import ACTION_MODES
from ga_drive_env.checks import check_bool, check_choice, check_int, check_real
from ga_drive_env.friction import FrictionProfile
from ga_drive_env.obstacles import EllipseObstacle
from ga_drive_env.reward import REWARD_MODES, RewardWeights
from ga_drive_env.tracks.track import Track
from ga_drive_env.traffic import TrafficConfig

V_REF_MAX = 40.0
"""Largest reference speed accepted [m/s]; the model and its tyres are not meant beyond."""
MAX_LAPS = 100.0
"""Largest number of laps of one episode [-]."""
MAX_DISTANCE = 100_000.0
"""Longest distance of one episode [m]."""
MAX_TIME_LIMIT = 100_000.0
"""Largest time limit [s]."""
MAX_OBSTACLES = 64
"""Most obstacles one episode may hold [-]."""
MAX_PREVIEW = 100
"""Most curvature preview points [-]."""
MAX_PREVIEW_SPACING = 50.0
"""Largest spacing of the preview points [m]."""
MAX_OBSTACLES_OBSERVED = 16
"""Most obstacle blocks in the observation [-]."""
MAX_OBSTACLE_RANGE = 500.0
"""Largest obstacle observation range [m]."""


@dataclass(frozen=True)
class EnvConfig:
    """Options of the urban-lap env (``gym.make`` keywords of the same names).

    ``None`` means "the scenario's default" for ``v_ref``, ``mu`` and ``obstacles``. Every
    field is checked at construction: a wrong type raises TypeError, a value out of range
    ValueError, each naming the field, what is allowed and the value.
    """

    scenario: str = "lap"
    """One of ``ga_drive_env.scenarios.SCENARIO_NAMES``."""
    v_ref: float | None = None
    """Reference speed [m/s], in [0, V_REF_MAX]; the ego also starts at this speed."""
    mu: float | FrictionProfile | None = None
    """Plant tyre-road friction [-], in (0, 2], away from the scenario's friction patches (the
    whole road on a scenario without any), or a :class:`FrictionProfile` that replaces the
    scenario's; planners keep their own nominal 0.7."""
    track: Any = "urban_lap"
    """``"urban_lap"``, ``"procedural:<seed>"`` (a generated urban road), a path to a CSV of
    centreline points (x,y [m]), or a Track."""
    laps: float = 1.0
    """Laps to drive before the episode is truncated as completed [-], in (0, MAX_LAPS]."""
    distance: float | None = None
    """Metres to drive before the episode is truncated as completed, instead of ``laps``
    (which must then stay 1) [m], in (0, MAX_DISTANCE]."""
    time_limit: float | None = None
    """Truncation time [s]; default: twice the lap time at v_ref plus 30 s."""
    obstacles: tuple[EllipseObstacle, ...] | None = None
    """Override of the scenario's obstacles (curvilinear frame, t = 0)."""
    action_mode: str = "rate"
    """``"rate"``: action = [d(delta)/dt, d(tau)/dt]; ``"absolute"``: [delta, tau] targets."""
    randomize: bool = False
    """Randomise start abscissa, offset, speed and obstacle placement at reset (for RL)."""
    v_ref_range: tuple[float, float] | None = None
    """Draw v_ref uniformly from this range at each reset (for RL) [m/s]."""
    n_preview: int = 10
    """Curvature preview points in the observation [-]."""
    preview_spacing: float = 3.0
    """Distance between preview points [m]."""
    n_obstacles_observed: int = 3
    """Obstacle blocks in the observation [-]."""
    obstacle_range: float = 50.0
    """Obstacles farther than this along the road are not observed [m]."""
    reward: str = "shaped"
    """``"shaped"``: bounded terms an RL agent learns from; ``"paper_cost"``: progress minus
    the paper's stage cost (:mod:`ga_drive_env.kernels.reward`)."""
    reward_weights: RewardWeights = field(default_factory=RewardWeights)
    """Weights and scales of the reward terms."""
    traffic: TrafficConfig | None = None
    """What ``scenario="random"`` draws at each reset (None: ``TrafficConfig()``); only with
    that scenario."""

    def __post_init__(self) -> None:
        owner = "EnvConfig"
        if not isinstance(self.scenario, str):
            raise TypeError(f"{owner}.scenario must be a str, got {self.scenario!r}")
        if self.v_ref is not None:
            check_real(owner, "v_ref", self.v_ref, 0.0, V_REF_MAX)
        if self.mu is not None and not isinstance(self.mu, FrictionProfile):
            check_real(owner, "mu", self.mu, 0.0, 2.0, low_open=True)
        if not isinstance(self.track, (str, os.PathLike, Track)):
            raise TypeError(f"{owner}.track must be 'urban_lap', 'procedural:N', a CSV path or "
                            f"a Track, got {self.track!r}")
        check_real(owner, "laps", self.laps, 0.0, MAX_LAPS, low_open=True)
        self._check_distance(owner)
        if self.time_limit is not None:
            check_real(owner, "time_limit", self.time_limit, 0.0, MAX_TIME_LIMIT,
                       low_open=True)
        if self.obstacles is not None:
            if not isinstance(self.obstacles, (tuple, list)):
                raise TypeError(f"{owner}.obstacles must be a tuple of EllipseObstacle, "
                                f"got {self.obstacles!r}")
            if len(self.obstacles) > MAX_OBSTACLES:
                raise ValueError(f"{owner}.obstacles must hold at most {MAX_OBSTACLES}, "
                                 f"got {len(self.obstacles)}")
            for i, ob in enumerate(self.obstacles):
                if not isinstance(ob, EllipseObstacle):
                    raise TypeError(f"{owner}.obstacles[{i}] must be an EllipseObstacle, "
                                    f"got {ob!r}")
        check_choice(owner, "action_mode", self.action_mode, ACTION_MODES)
        check_bool(owner, "randomize", self.randomize)
        if self.v_ref_range is not None:
            if not isinstance(self.v_ref_range, (tuple, list)) or len(self.v_ref_range) != 2:
                raise TypeError(f"{owner}.v_ref_range must be (low, high), "
                                f"got {self.v_ref_range!r}")
            low = check_real(owner, "v_ref_range[0]", self.v_ref_range[0], 0.0, V_REF_MAX)
            check_real(owner, "v_ref_range[1]", self.v_ref_range[1], low, V_REF_MAX)
        check_int(owner, "n_preview", self.n_preview, 0, MAX_PREVIEW)
        check_real(owner, "preview_spacing", self.preview_spacing, 0.0, MAX_PREVIEW_SPACING,
                   low_open=True)
        check_int(owner, "n_obstacles_observed", self.n_obstacles_observed, 0,
                  MAX_OBSTACLES_OBSERVED)
        check_real(owner, "obstacle_range", self.obstacle_range, 0.0, MAX_OBSTACLE_RANGE,
                   low_open=True)
        check_choice(owner, "reward", self.reward, REWARD_MODES)
        if not isinstance(self.reward_weights, RewardWeights):
            raise TypeError(f"{owner}.reward_weights must be a RewardWeights, "
                            f"got {self.reward_weights!r}")
        if self.traffic is not None and not isinstance(self.traffic, TrafficConfig):
            raise TypeError(f"{owner}.traffic must be a TrafficConfig or None, "
                            f"got {self.traffic!r}")

    def _check_distance(self, owner: str) -> None:
        """``distance`` is in range and replaces ``laps`` (which must then stay 1)."""
        if self.distance is None:
            return
        check_real(owner, "distance", self.distance, 0.0, MAX_DISTANCE, low_open=True)
        if self.laps != 1.0:
            raise ValueError(f"{owner}.distance replaces laps: give one of them, got "
                             f"laps={self.laps!r} and distance={self.distance!r}")
