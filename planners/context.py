"""What a policy may know about the world: public track, nominal vehicle, control period."""

from __future__ import annotations

from dataclasses import dataclass, field

from ga_drive_env.track import Track
from ga_drive_env.vehicle import VehicleParams


@dataclass(frozen=True)
class PolicyContext:
    """Everything a policy is built from. The plant's true friction is deliberately absent.

    Attributes:
        track: the public road (centreline, width, lateral bounds b_yl..b_yh).
        vehicle: nominal vehicle parameters (planner friction mu = 0.7 by default).
        dt: control period [s] (20 Hz: 0.05 s).
        action_mode: the env's action mode ("rate" or "absolute").
    """

    track: Track
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    dt: float = 0.05
    action_mode: str = "rate"

    def __post_init__(self) -> None:
        if not self.dt > 0:
            raise ValueError(f"PolicyContext.dt must be > 0, got {self.dt}")
        if self.action_mode not in ("rate", "absolute"):
            raise ValueError(
                f"PolicyContext.action_mode must be 'rate' or 'absolute', got {self.action_mode!r}")

    @classmethod
    def from_env(cls, env) -> PolicyContext:
        """Context from a (possibly wrapped) ``UrbanLapEnv``: its public track and nominal car."""
        base = env.unwrapped
        return cls(track=base.track, vehicle=base.nominal_vehicle, dt=base.dt,
                   action_mode=base.config.action_mode)
