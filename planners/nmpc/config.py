"""Settings of the gradient NMPC reference (no CasADi import, so options validate without it)."""

from __future__ import annotations

from dataclasses import dataclass

from ga_drive_env.checks import check_count, check_positive
from planners.horizon import HorizonConfig


@dataclass(frozen=True)
class NMPCConfig(HorizonConfig):
    """Settings of the NMPC policy (docs/optimality.md).

    The horizon, model step and weights are :class:`planners.horizon.HorizonConfig`'s, the
    same as GA-MPC's, so both solve one problem.
    """

    max_iter: int = 100
    """IPOPT iterations per solve at most [-]."""
    tol: float = 1e-6
    """IPOPT's convergence tolerance (its ``tol``) [-]."""
    acceptable_tol: float = 1e-3
    """IPOPT's ``acceptable_tol`` [-]: a point whose error stays below it for 10 iterations
    while the objective changes by less than 1e-4 (relative) counts as solved. This ends the
    cycling at a kink of the model (the brake fade at walking pace, where the torque crosses
    zero) within about 1e-5 of the cost."""
    print_level: int = 0
    """IPOPT's print level, 0 (silent) to 12 [-]."""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_count("NMPCConfig", "max_iter", self.max_iter, 1)
        check_positive("NMPCConfig", "tol", self.tol)
        check_positive("NMPCConfig", "acceptable_tol", self.acceptable_tol)
        check_count("NMPCConfig", "print_level", self.print_level, 0)
        if self.print_level > 12:
            raise ValueError(f"NMPCConfig.print_level must be in [0, 12], got {self.print_level}")
