"""GA-MPC and MPPI that plan with an online friction estimate (docs/adaptive.md).

Each ``act`` first feeds the measured state to a
:class:`planners.estimation.FrictionEstimator`, then hands its estimate to the planner
(``set_friction``), which plans with it, and only with it, in place of the nominal mu. The
tyre table is ``F / D``, so the same table serves every mu; the planner's bounds, cost
weights, horizon and random draws stay the same. With the estimate frozen at the nominal
0.7, ``ga-mpc-adaptive`` therefore returns exactly ``ga-mpc``'s plans (and
``mppi-adaptive`` ``mppi``'s), which ``tests/unit/test_adaptive.py`` checks.

The estimate, its standard deviation, whether the last period updated it and how many
periods did so far are the policy's :meth:`AdaptivePlanner.diagnostics` (recorded per step by
:func:`planners.evaluation.episode.run_episode`) and are added to ``last_plan.stats``.
The policy never sees the plant's mu.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ga_drive_env.info import StepInfo
from planners.base import Plan
from planners.context import PolicyContext
from planners.estimation import FrictionEstimator, FrictionEstimatorConfig
from planners.ga_mpc import GAConfig, GaMpcPolicy
from planners.guard import ActionGuard
from planners.mppi import MPPIConfig, MppiPolicy


@dataclass(frozen=True)
class GaMpcAdaptiveConfig(GAConfig, FrictionEstimatorConfig):
    """:class:`planners.ga_mpc.GAConfig` plus the estimator's settings (one flat option list)."""

    def __post_init__(self) -> None:
        GAConfig.__post_init__(self)
        FrictionEstimatorConfig.__post_init__(self)


@dataclass(frozen=True)
class MppiAdaptiveConfig(MPPIConfig, FrictionEstimatorConfig):
    """:class:`planners.mppi.MPPIConfig` plus the estimator's settings (one flat option list)."""

    def __post_init__(self) -> None:
        MPPIConfig.__post_init__(self)
        FrictionEstimatorConfig.__post_init__(self)


class AdaptivePlanner:
    """A planner with ``set_friction`` driven by a friction estimator (composition).

    Attributes:
        planner: the wrapped :class:`~planners.ga_mpc.GaMpcPolicy` or
            :class:`~planners.mppi.MppiPolicy`; its ``config`` is this policy's.
        estimator: the :class:`~planners.estimation.FrictionEstimator`.
    """

    def __init__(self, planner: GaMpcPolicy | MppiPolicy, estimator: FrictionEstimator) -> None:
        self.planner = planner
        self.estimator = estimator
        self.reset()

    @property
    def context(self) -> PolicyContext:
        """The planner's context."""
        return self.planner.context

    @property
    def config(self) -> GaMpcAdaptiveConfig | MppiAdaptiveConfig:
        """The planner's and the estimator's settings."""
        return self.planner.config

    @property
    def guard(self) -> ActionGuard:
        """The planner's action guard (every action passes it)."""
        return self.planner.guard

    @guard.setter
    def guard(self, guard: ActionGuard) -> None:
        self.planner.guard = guard

    def reset(self, *, seed: int | None = None) -> None:
        """Reset the planner (seeded) and the estimate to the nominal mu."""
        self.planner.reset(seed=seed)
        self.estimator.reset()
        self.planner.set_friction(self.estimator.mu)
        self._diagnostics = self.estimator.diagnostics()
        self._plan_seen: Plan | None = None
        self._plan_shown: Plan | None = None

    def act(self, obs: np.ndarray, info: StepInfo) -> np.ndarray:
        """Update the estimate from ``info["state"]``, then plan with it (the planner's action)."""
        self.estimator.observe(info["state"], info.get("time"))
        self.planner.set_friction(self.estimator.mu)
        self._diagnostics = self.estimator.diagnostics()
        return self.planner.act(obs, info)

    def diagnostics(self) -> dict[str, float]:
        """The estimate behind the latest action (:meth:`FrictionEstimator.diagnostics`)."""
        return dict(self._diagnostics)

    @property
    def last_plan(self) -> Plan | None:
        """The planner's latest plan, its ``stats`` joined by :meth:`diagnostics`."""
        plan = self.planner.last_plan
        if plan is None:
            return None
        if plan is not self._plan_seen:
            self._plan_seen = plan
            self._plan_shown = dataclasses.replace(plan, stats={**plan.stats,
                                                                **self._diagnostics})
        return self._plan_shown


class GaMpcAdaptivePolicy(AdaptivePlanner):
    """``ga-mpc-adaptive``: GA-MPC planning with the online friction estimate."""

    def __init__(self, context: PolicyContext, config: GaMpcAdaptiveConfig | None = None) -> None:
        config = config if config is not None else GaMpcAdaptiveConfig()
        super().__init__(GaMpcPolicy(context, config),
                         FrictionEstimator(context.vehicle, config.estimator_config(), context.dt))

    @property
    def stats(self) -> dict[str, float]:
        """The GA's counters since the last reset, and the estimate."""
        return {**self.planner.stats, **self._diagnostics}


class MppiAdaptivePolicy(AdaptivePlanner):
    """``mppi-adaptive``: MPPI planning with the online friction estimate."""

    def __init__(self, context: PolicyContext, config: MppiAdaptiveConfig | None = None) -> None:
        config = config if config is not None else MppiAdaptiveConfig()
        super().__init__(MppiPolicy(context, config),
                         FrictionEstimator(context.vehicle, config.estimator_config(), context.dt))
