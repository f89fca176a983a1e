"""Vehicle parameters of the Pacejka single-track model (docs/design.md §3), SI units.

The paper gives no numbers; these defaults describe a 4.0 m x 1.9 m subcompact. With them,
8 m/s and delta = 0.5 rad settle on a circle of about 5.3 m, and the tyres saturate at
``mu * g`` of lateral acceleration.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import cached_property

from ga_drive_env.kernels.vehicle import VehicleKernelParams

GRAVITY = 9.81
"""Gravitational acceleration [m/s^2]."""


@dataclass(frozen=True)
class VehicleParams:
    """Single-track vehicle with Pacejka lateral tyres (paper eq:GA_model..eq:GA_model4)."""

    m: float = 1200.0
    """Total mass M [kg]."""
    j: float = 1700.0
    """Yaw inertia J [kg m^2]."""
    l_f: float = 1.1
    """CoG to front axle [m]."""
    l_r: float = 1.4
    """CoG to rear axle [m]."""
    r_r: float = 0.3
    """Rear wheel radius R_r [m]; F_rl = tau / R_r."""
    c_aero: float = 0.38
    """Aerodynamic drag coefficient, F_aero = c_aero * V_x^2 [N s^2/m^2]."""
    eps0: float = 0.5
    """Slip-angle regulariser at rest, eps = eps0 * exp(-V_x) [m/s]."""
    b: float = 10.0
    """Pacejka stiffness factor B [-]."""
    c: float = 1.9
    """Pacejka shape factor C [-]."""
    e: float = 0.97
    """Pacejka curvature factor E [-]."""
    mu: float = 0.7
    """Tyre-road friction coefficient [-]; D = mu * F_z."""
    delta_max: float = 0.5
    """Steering bound, |delta| <= delta_max [rad]."""
    tau_min: float = -1200.0
    """Lowest (braking) torque per rear wheel [N m]."""
    tau_max: float = 600.0
    """Highest (driving) torque per rear wheel [N m]."""
    ddelta_max: float = 1.0
    """Steering-rate bound, |d(delta)/dt| <= ddelta_max [rad/s]."""
    dtau_max: float = 5000.0
    """Torque-rate bound, |d(tau)/dt| <= dtau_max [N m/s]."""
    length: float = 4.0
    """Body length, for drawing [m]."""
    width: float = 1.9
    """Body width, for drawing [m]."""
    semi_axes: tuple[float, float] = (2.0, 0.95)
    """Ellipse that stands for the car in collision checks, (along, across) [m]."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            values = value if isinstance(value, tuple) else (value,)
            for v in values:
                if not math.isfinite(v):
                    raise ValueError(f"VehicleParams.{f.name} must be finite, got {value!r}")
        positive = ("m", "j", "l_f", "l_r", "r_r", "eps0", "b", "c", "mu", "delta_max",
                    "tau_max", "ddelta_max", "dtau_max", "length", "width")
        for name in positive:
            if getattr(self, name) <= 0:
                raise ValueError(f"VehicleParams.{name} must be > 0, got {getattr(self, name)}")
        if self.c_aero < 0:
            raise ValueError(f"VehicleParams.c_aero must be >= 0, got {self.c_aero}")
        if self.tau_min >= 0:
            raise ValueError(f"VehicleParams.tau_min must be < 0, got {self.tau_min}")
        if not 0 <= self.e <= 1:
            raise ValueError(f"VehicleParams.e must be in [0, 1], got {self.e}")
        if len(self.semi_axes) != 2 or min(self.semi_axes) <= 0:
            raise ValueError(
                f"VehicleParams.semi_axes must be two values > 0, got {self.semi_axes}")

    @property
    def wheelbase(self) -> float:
        """l_f + l_r [m]."""
        return self.l_f + self.l_r

    def drag_force(self, vx: float) -> float:
        """Aerodynamic drag F_aero = c_aero V_x |V_x| at speed ``vx`` [m/s], in N."""
        return self.c_aero * vx * abs(vx)

    def drag_torque(self, vx: float) -> float:
        """Torque on each rear wheel that balances drag at speed ``vx`` [m/s], in N m."""
        return self.drag_force(vx) * self.r_r / 2.0

    @property
    def fz(self) -> float:
        """Vertical load per wheel, F_z = M g / 4 [N]."""
        return self.m * GRAVITY / 4.0

    @property
    def peak_force(self) -> float:
        """Pacejka peak D = mu * F_z per tyre [N]."""
        return self.mu * self.fz

    @cached_property
    def _kernel(self) -> VehicleKernelParams:
        return VehicleKernelParams(
            m=self.m, j=self.j, l_f=self.l_f, l_r=self.l_r, r_r=self.r_r, c_aero=self.c_aero,
            eps0=self.eps0, fz=self.fz, b=self.b, c=self.c, e=self.e, mu=self.mu,
            delta_max=self.delta_max, tau_min=self.tau_min, tau_max=self.tau_max,
            ddelta_max=self.ddelta_max, dtau_max=self.dtau_max,
        )

    def kernel(self) -> VehicleKernelParams:
        """The parameters as a NamedTuple that numba kernels accept (built once)."""
        return self._kernel


def default_vehicle() -> VehicleParams:
    """The subcompact of docs/design.md §3.2 with the planner's nominal dry friction mu = 0.7."""
    return VehicleParams()
