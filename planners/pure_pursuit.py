"""Pure-pursuit steering with PI speed control on the centreline: blind to obstacles.

The baseline shows what planning buys: it follows the road well and hits whatever is on it.
Speed is capped in curves so that the lateral acceleration on the previewed curvature stays
below ``lateral_accel_max`` (otherwise it could not drive turn 2 at 8 m/s at all).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ga_drive_env.action import action_for_rates, rates_towards
from ga_drive_env.info import StepInfo
from ga_drive_env.state import IX_DELTA, IX_PSI, IX_S, IX_TAU, IX_VX, IX_Y
from planners.context import PolicyContext
from planners.guard import ActionGuard


@dataclass(frozen=True)
class PurePursuitConfig:
    """Gains of the pure-pursuit baseline."""

    lookahead_time: float = 0.8
    """Look-ahead distance per unit speed [s]."""
    lookahead_min: float = 4.0
    """Shortest look-ahead distance [m]."""
    kp: float = 300.0
    """Proportional speed gain, torque per speed error [N m s/m]."""
    ki: float = 60.0
    """Integral speed gain [N m/m]."""
    integral_limit: float = 5.0
    """Anti-windup bound on the integrated speed error [m]."""
    lateral_accel_max: float = 4.0
    """Curve speed cap sqrt(a / kappa) on the previewed curvature [m/s^2]."""
    preview_distance: float = 25.0
    """Curvature preview for the speed cap [m]."""

    def __post_init__(self) -> None:
        for name in ("lookahead_time", "lookahead_min", "lateral_accel_max",
                     "preview_distance", "integral_limit"):
            if not getattr(self, name) > 0:
                raise ValueError(f"PurePursuitConfig.{name} must be > 0, got "
                                 f"{getattr(self, name)}")
        for name in ("kp", "ki"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"PurePursuitConfig.{name} must be >= 0, got "
                                 f"{getattr(self, name)}")


class PurePursuitPolicy:
    """Pure pursuit on the centreline (rear-axle geometry) + PI on speed."""

    def __init__(self, context: PolicyContext, config: PurePursuitConfig | None = None) -> None:
        self.context = context
        self.config = config or PurePursuitConfig()
        self._integral = 0.0
        self._preview = np.linspace(0.0, self.config.preview_distance, 11)
        self.guard = ActionGuard(context)

    def reset(self, *, seed: int | None = None) -> None:
        """Clear the speed integrator (the policy is deterministic; ``seed`` is unused)."""
        self._integral = 0.0
        self.guard.reset()

    def target_speed(self, s: float, v_ref: float) -> float:
        """v_ref, capped by sqrt(a_max / kappa) over the curvature preview [m/s]."""
        kappa = np.max(np.abs(self.context.track.curvature(s + self._preview)))
        return min(v_ref, math.sqrt(self.config.lateral_accel_max / max(kappa, 1e-6)))

    def act(self, obs: np.ndarray, info: StepInfo) -> np.ndarray:
        """Normalised action steering toward the look-ahead point at the capped speed."""
        ctx, cfg, veh = self.context, self.config, self.context.vehicle
        x = info["state"]
        vx = x[IX_VX]
        psi = x[IX_PSI]
        pos = ctx.track.to_global(x[IX_S], x[IX_Y])
        rear = pos - veh.l_r * np.array([math.cos(psi), math.sin(psi)])
        lookahead = max(cfg.lookahead_min, cfg.lookahead_time * vx)
        target = ctx.track.position(x[IX_S] + lookahead)
        alpha = math.atan2(target[1] - rear[1], target[0] - rear[0]) - psi
        distance = math.hypot(target[1] - rear[1], target[0] - rear[0])
        delta = math.atan(2.0 * veh.wheelbase * math.sin(alpha) / max(distance, 1e-3))

        error = self.target_speed(x[IX_S], info["v_ref"]) - vx
        self._integral = float(np.clip(self._integral + error * ctx.dt,
                                       -cfg.integral_limit, cfg.integral_limit))
        tau = veh.drag_torque(vx) + cfg.kp * error + cfg.ki * self._integral
        targets = np.array([np.clip(delta, -veh.delta_max, veh.delta_max),
                            np.clip(tau, veh.tau_min, veh.tau_max)])
        u = rates_towards(targets, x[IX_DELTA], x[IX_TAU], ctx.dt, veh)
        # Rounded to float32 as this baseline always has, so that its published results stay
        # bit-identical; the guard widens it exactly to float64.
        action = action_for_rates(u, x, ctx.action_mode, ctx.dt, veh).astype(np.float32)
        return self.guard(action, x)
