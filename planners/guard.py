"""The one action guard that every policy's ``act`` ends with.

A policy computes its action its own way, then hands it to its :class:`ActionGuard`, which
enforces the contract of :class:`planners.base.Policy`:

1. shape (2,), else ValueError (a bug in the policy, not a state to recover from);
2. finite, else the **hold action**: zero input rates, which keeps the steering angle and
   the torque (in ``"rate"`` mode the action 0; in ``"absolute"`` mode the current
   [delta, tau] as targets; when the state itself is not finite, the action 0);
3. clipped to [-1, 1];
4. float64.

Why float64 and not the float32 of the env's ``Box``: the env reads the action as Python
floats, so GA-MPC's and MPPI's float64 actions reach the plant unrounded, and their published
results depend on it (rounding them to float32 moves the MPPI lap on ``parked`` at 8 m/s,
seed 0, from 67.25 s to 74.5 s). float32 actions (SB3, pure pursuit) widen exactly.

Planner-specific fallbacks (GA-MPC's and MPPI's previous plan shifted by one control period)
are planning logic and stay in the planners; the guard is the generic last line.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ga_drive_env.action import action_for_rates
from ga_drive_env.state import NU
from planners.context import PolicyContext

ACTION_SHAPE = (2,)
"""Shape of the env's normalised action [-]."""


def hold_action(state: np.ndarray, context: PolicyContext) -> np.ndarray:
    """(2,) action of zero input rates from ``state``; the action 0 if the state is not finite."""
    state = np.asarray(state, dtype=np.float64)
    if not np.all(np.isfinite(state)):
        return np.zeros(2)
    return action_for_rates(np.zeros(NU), state, context.action_mode, context.dt,
                            context.vehicle)


def guard_action(action: np.ndarray, fallback: np.ndarray | Callable[[], np.ndarray]
                 ) -> np.ndarray:
    """``action`` as a finite float64 (2,) array inside [-1, 1].

    Args:
        action: the policy's normalised action.
        fallback: the action to use when ``action`` is not finite, or a function returning it
            (called only then); it must itself be finite, of shape (2,).

    Raises:
        ValueError: if ``action`` (or the fallback it needs) does not have shape (2,), or the
            fallback is not finite.
    """
    a = np.asarray(action, dtype=np.float64)
    if a.shape != ACTION_SHAPE:
        raise ValueError(f"policy action must have shape {ACTION_SHAPE}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        a = np.asarray(fallback() if callable(fallback) else fallback, dtype=np.float64)
        if a.shape != ACTION_SHAPE or not np.all(np.isfinite(a)):
            raise ValueError(f"fallback action must be finite with shape {ACTION_SHAPE}, "
                             f"got {a!r}")
    return np.clip(a, -1.0, 1.0)


class ActionGuard:
    """:func:`guard_action` with the hold action as fallback, counting its interventions.

    Each policy owns one (``policy.guard``), resets it in its ``reset`` and returns
    ``self.guard(action, state)`` from ``act``.
    """

    def __init__(self, context: PolicyContext) -> None:
        self.context = context
        self.reset()

    def reset(self) -> None:
        """Zero the counters."""
        self.n_actions = 0
        self.n_nonfinite = 0
        self.n_clipped = 0

    @property
    def stats(self) -> dict[str, float]:
        """Counters since the last reset: actions guarded, replaced (non-finite), clipped."""
        return {"n_actions": float(self.n_actions), "n_nonfinite": float(self.n_nonfinite),
                "n_clipped": float(self.n_clipped)}

    def __call__(self, action: np.ndarray, state: np.ndarray) -> np.ndarray:
        """The guarded ``action``; ``state`` (NX,) is the plant state the hold action keeps."""
        raw = np.asarray(action, dtype=np.float64)
        out = guard_action(raw, lambda: hold_action(state, self.context))
        self.n_actions += 1
        if not np.all(np.isfinite(raw)):
            self.n_nonfinite += 1
        elif np.any(out != raw):
            self.n_clipped += 1
        return out
