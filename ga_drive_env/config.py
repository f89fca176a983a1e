"""EnvConfig: every option of ``GaDrive/UrbanLap-v0``, validated once at construction."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ga_drive_env.action import ACTION_MODES
from ga_drive_env.obstacles import EllipseObstacle


@dataclass(frozen=True)
class EnvConfig:
    """Options of the urban-lap env (``gym.make`` keywords of the same names).

    ``None`` means "the scenario's default" for ``v_ref``, ``mu`` and ``obstacles``.
    """

    scenario: str = "lap"
    """One of ``ga_drive_env.scenarios.SCENARIO_NAMES``."""
    v_ref: float | None = None
    """Reference speed [m/s], >= 0; the ego also starts at this speed."""
    mu: float | None = None
    """Plant tyre-road friction [-], > 0; planners keep their own nominal 0.7."""
    track: Any = "urban_lap"
    """``"urban_lap"``, a path to a CSV of centreline points (x,y [m]), or a Track."""
    laps: float = 1.0
    """Laps to drive before the episode is truncated as completed [-]."""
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
    progress_weight: float = 1.0
    """Reward per metre of progress along the centreline [1/m]."""
    cost_scale: float = 20.0 / 3.0
    """Reward per unit of the paper's stage cost times dt [-].

    Progress pays 1 per metre and the stage cost holds (w4 / 2) (V_x - v_ref)^2, so the
    reward-optimal cruise is v_ref + 1 / (cost_scale * w4) = v_ref + 5 m/s with w4 = 0.03:
    the progress term keeps an agent from learning to stop, the cost term from racing.
    20 / 3 keeps the tracking part of the reward the shipped PPO policy was trained with
    (2 times the weights before they were scaled by 0.3); its soft-constraint part is now
    3.3 times larger (``planners/rl/data/ppo_urban_lap/README.md``)."""
    terminal_penalty: float = 50.0
    """Reward subtracted on collision, leaving the road or losing control [-]."""

    def __post_init__(self) -> None:
        def fail(name: str, allowed: str, value: object) -> None:
            raise ValueError(f"EnvConfig.{name} must be {allowed}, got {value!r}")

        if self.v_ref is not None and not (math.isfinite(self.v_ref) and self.v_ref >= 0):
            fail("v_ref", "a finite speed >= 0 m/s", self.v_ref)
        if self.mu is not None and not (math.isfinite(self.mu) and 0 < self.mu <= 2):
            fail("mu", "in (0, 2]", self.mu)
        if not (math.isfinite(self.laps) and self.laps > 0):
            fail("laps", "> 0", self.laps)
        if self.time_limit is not None and not self.time_limit > 0:
            fail("time_limit", "> 0 s", self.time_limit)
        if self.v_ref_range is not None and not (
                len(self.v_ref_range) == 2 and 0 <= self.v_ref_range[0] <= self.v_ref_range[1]
                and math.isfinite(self.v_ref_range[1])):
            fail("v_ref_range", "(low, high) with 0 <= low <= high", self.v_ref_range)
        if self.action_mode not in ACTION_MODES:
            fail("action_mode", f"one of {ACTION_MODES}", self.action_mode)
        if self.n_preview < 0 or self.n_obstacles_observed < 0:
            fail("n_preview/n_obstacles_observed", ">= 0", (self.n_preview,
                                                           self.n_obstacles_observed))
        for name in ("preview_spacing", "obstacle_range"):
            if not getattr(self, name) > 0:
                fail(name, "> 0 m", getattr(self, name))
        for name in ("progress_weight", "cost_scale", "terminal_penalty"):
            if not getattr(self, name) >= 0:
                fail(name, ">= 0", getattr(self, name))
        if self.obstacles is not None and not all(
                isinstance(o, EllipseObstacle) for o in self.obstacles):
            fail("obstacles", "a sequence of EllipseObstacle", self.obstacles)
