"""Reward: progress along the road minus the paper's stage cost (SPEC §5).

RL and GA-MPC chase the same objective: the cost term is eq:GA_cost1's stage cost
``(L_state + L_U) / 2 + L_cnstr`` times the control period, with the weights GA-MPC uses
(``CostWeights()``), evaluated on the plant state after each control period with the env's
accurate obstacle gaps (computed in :func:`ga_drive_env.kernels.step.control_step`).
"""

from __future__ import annotations

from ga_drive_env.config import EnvConfig
from ga_drive_env.cost import CostKernelParams, CostWeights, cost_params
from ga_drive_env.tracks.track import Track
from ga_drive_env.vehicle import VehicleParams


class RewardModel:
    """Named reward terms of one control period."""

    def __init__(self, config: EnvConfig, vehicle: VehicleParams, track: Track,
                 weights: CostWeights | None = None) -> None:
        self._config = config
        self.cost: CostKernelParams = cost_params(weights or CostWeights(), vehicle,
                                                  (track.bound_low, track.bound_high))

    def terms(self, progress: float, step_cost: float, terminated: bool) -> dict[str, float]:
        """Weighted ``progress`` [m], ``cost`` and ``terminal`` penalties, as floats."""
        cfg = self._config
        return {
            "progress": cfg.progress_weight * progress,
            "cost": -cfg.cost_scale * step_cost,
            "terminal": -cfg.terminal_penalty if terminated else 0.0,
        }
