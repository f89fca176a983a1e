"""Reward: progress along the road minus the paper's stage cost (SPEC §5).

RL and GA-MPC chase the same objective: the cost term is eq:GA_cost1's stage cost with the
weights GA-MPC uses (``CostWeights()``), evaluated on the plant state after each control
period with the env's accurate obstacle gaps.
"""

from __future__ import annotations

import numpy as np

from ga_drive_env.config import EnvConfig
from ga_drive_env.cost import CostWeights, cost_params
from ga_drive_env.kernels.cost import stage_cost
from ga_drive_env.state import IX_S
from ga_drive_env.track import Track
from ga_drive_env.vehicle import VehicleParams


class RewardModel:
    """Named reward terms of one control period."""

    def __init__(self, config: EnvConfig, vehicle: VehicleParams, track: Track,
                 period: float = 0.05, weights: CostWeights | None = None) -> None:
        self._config = config
        self._period = period
        self._cost = cost_params(weights or CostWeights(), vehicle,
                                 (track.bound_low, track.bound_high))

    def stage_cost(self, state: np.ndarray, u: np.ndarray, v_ref: float,
                   gaps: np.ndarray) -> float:
        """Paper stage cost times the control period: (L_state + L_U) / 2 + L_cnstr [-]."""
        l_state, l_input, l_cnstr, l_obs = stage_cost(state, u, v_ref, gaps, self._cost)
        return (0.5 * l_state + 0.5 * l_input + l_cnstr + l_obs) * self._period

    def terms(self, previous: np.ndarray, state: np.ndarray, stage_cost: float,
              terminated: bool) -> dict[str, float]:
        """``progress`` [m] weighted, ``cost`` and ``terminal`` penalties, all as floats."""
        cfg = self._config
        return {
            "progress": cfg.progress_weight * float(state[IX_S] - previous[IX_S]),
            "cost": -cfg.cost_scale * stage_cost,
            "terminal": -cfg.terminal_penalty if terminated else 0.0,
        }
