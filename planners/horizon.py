"""The prediction horizon and cost of the planners (GA-MPC, MPPI and NMPC share it)."""

from __future__ import annotations

from dataclasses import dataclass, field

from ga_drive_env.checks import check_count, check_positive
from ga_drive_env.cost import CostWeights


@dataclass(frozen=True)
class HorizonConfig:
    """N steps of ``dt``, the model integrated at ``model_dt``, scored with ``weights``.

    Subclasses add their own fields; errors name the subclass (``GAConfig.dt ...``).
    """

    n_steps: int = 20
    """Horizon N, number of horizon steps [-]."""
    dt: float = 0.12
    """Horizon step [s], also the step of the cost's sums (eq:GA_cost1, eq:GA_cost6)."""
    model_dt: float = 0.06
    """Model integration step inside a horizon step [s]; ``dt`` must be a multiple of it."""
    weights: CostWeights = field(default_factory=CostWeights)
    """Cost weights of eq:GA_cost1..eq:GA_cost6."""

    def __post_init__(self) -> None:
        owner = type(self).__name__
        check_count(owner, "n_steps", self.n_steps, 2)
        check_positive(owner, "dt", self.dt)
        check_positive(owner, "model_dt", self.model_dt)
        ratio = self.dt / self.model_dt
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(f"{owner}.dt ({self.dt}) must be a multiple of "
                             f"{owner}.model_dt ({self.model_dt})")
        if not isinstance(self.weights, CostWeights):
            raise ValueError(f"{owner}.weights must be CostWeights, got {self.weights!r}")

    @property
    def n_sub(self) -> int:
        """Model steps per horizon step [-]."""
        return round(self.dt / self.model_dt)
