"""What a policy may know: public track, nominal vehicle, control period, each step's info."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ga_drive_env.info import StepInfo
from ga_drive_env.kernels.obstacles import NO
from ga_drive_env.state import NX
from ga_drive_env.tracks.track import Track
from ga_drive_env.vehicle import VehicleParams


@dataclass(frozen=True)
class PolicyContext:
    """Everything a policy is built from. The plant's true friction is deliberately absent.

    Attributes:
        track: the public road (centreline, widths along s, lateral bounds b_yl..b_yh; its
            ``table()`` moves the bounds with the road's edges).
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


def parse_info(info: StepInfo) -> tuple[np.ndarray, np.ndarray, float]:
    """``(state (NX,), obstacles (K, NO), v_ref)`` from ``info`` as float64, shapes checked.

    Raises:
        ValueError: naming the key whose shape is wrong.
    """
    state = np.ascontiguousarray(info["state"], dtype=np.float64)
    if state.shape != (NX,):
        raise ValueError(f"info['state'] must have shape ({NX},), got {state.shape}")
    obstacles = np.ascontiguousarray(info["obstacles"], dtype=np.float64).reshape(-1, NO)
    return state, obstacles, float(info["v_ref"])
