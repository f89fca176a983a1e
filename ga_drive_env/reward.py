"""Reward weights of the env; the terms themselves are the kernel in kernels/reward.py.

``EnvConfig.reward = "shaped"`` (default) is the bounded reward an off-the-shelf PPO learns
from; ``"paper_cost"`` is progress minus the paper's stage cost. The paper's stage cost is in
``info["stage_cost"]`` in both modes (the evaluation's ``closed_loop_cost`` sums it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from ga_drive_env.kernels.reward import (
    REWARD_PAPER_COST,
    REWARD_SHAPED,
    REWARD_TERM_NAMES,
    RewardKernelParams,
)

REWARD_MODES = ("shaped", "paper_cost")
"""Names of the reward modes, in the order of their kernel codes."""
__all__ = ["REWARD_MODES", "REWARD_TERM_NAMES", "RewardWeights"]


@dataclass(frozen=True)
class RewardWeights:
    """Weights and scales of the reward terms (table in :mod:`ga_drive_env.kernels.reward`).

    Shaped-mode defaults: a step at v_ref on the centreline earns 1; each penalty is at most
    its weight; a collision or leaving the road costs ``terminal``, 30 steps of driving well.
    """

    progress: float = 1.0
    """Reward of a step that covers v_ref * dt along the road [-]."""
    speed: float = 0.5
    """Largest speed-error penalty per step (reached at |V_x - v_ref| >= v_ref) [-]."""
    lateral: float = 0.2
    """Largest penalty per step for the offset from the centreline (reached at the bound) [-]."""
    edge: float = 1.0
    """Largest extra penalty per step near the bound (from edge_start of it to the bound) [-]."""
    edge_start: float = 0.75
    """Fraction of the lateral bound where the edge penalty starts, in [0, 1) [-]."""
    obstacle: float = 0.3
    """Largest obstacle-proximity penalty per step (reached at contact) [-]."""
    obstacle_distance: float = 1.5
    """Gap below which the proximity penalty starts [m]."""
    comfort: float = 0.05
    """Largest input-rate penalty per step (both rates at their bounds) [-]."""
    terminal: float = 30.0
    """Penalty on collision, leaving the road or losing control [-]."""
    paper_progress: float = 1.0
    """``paper_cost`` mode: reward per metre of progress [1/m]."""
    paper_cost_scale: float = 20.0 / 3.0
    """``paper_cost`` mode: reward per unit of the paper's stage cost times dt [-]."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise TypeError(f"RewardWeights.{f.name} must be a real number, got {value!r}")
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"RewardWeights.{f.name} must be finite and >= 0, got {value!r}")
        if not self.edge_start < 1.0:
            raise ValueError(f"RewardWeights.edge_start must be in [0, 1), got {self.edge_start!r}")
        if not self.obstacle_distance > 0.0:
            raise ValueError(f"RewardWeights.obstacle_distance must be > 0 m, got "
                             f"{self.obstacle_distance!r}")

    def kernel(self, mode: str, bounds: tuple[float, float], ddelta_max: float,
               dtau_max: float) -> RewardKernelParams:
        """Kernel parameters for ``mode``, the lateral ``bounds`` (b_yl, b_yh) [m] and rates."""
        code = REWARD_SHAPED if mode == "shaped" else REWARD_PAPER_COST
        return RewardKernelParams(
            code, float(self.progress), float(self.speed), float(self.lateral),
            float(self.edge), float(self.edge_start), float(self.obstacle),
            float(self.obstacle_distance), float(self.comfort), float(self.terminal),
            float(self.paper_progress), float(self.paper_cost_scale), float(bounds[0]),
            float(bounds[1]), float(ddelta_max), float(dtau_max))

