"""The protocol every controller follows, and the plan a planner may expose."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from ga_drive_env.info import StepInfo


@dataclass(frozen=True)
class Plan:
    """A planner's prediction over its horizon, replaced (never mutated) on each ``act``.

    Attributes:
        t: (N + 1,) time from now [s].
        states: (N + 1, NX) predicted states, SI, layout of :mod:`ga_drive_env.state`.
        inputs: (N, NU) planned inputs [rad/s, N m/s].
        cost: total cost L_tot of the returned plan [-].
        stats: solver statistics (generations, best fitness, rollouts, ...).
    """

    t: np.ndarray
    states: np.ndarray
    inputs: np.ndarray
    cost: float
    stats: Mapping[str, float] = field(default_factory=dict)


class Policy(Protocol):
    """A controller: reset with a seed, then map (observation, info) to a normalised action."""

    def reset(self, *, seed: int | None = None) -> None:
        """Forget the previous episode; seed any randomness."""

    def act(self, obs: np.ndarray, info: StepInfo) -> np.ndarray:
        """Normalised env action, shape (2,), finite and inside [-1, 1]."""


@runtime_checkable
class SupportsPlan(Protocol):
    """A policy that can show its planned horizon."""

    @property
    def last_plan(self) -> Plan | None:
        """The plan behind the latest action, or None before the first."""
