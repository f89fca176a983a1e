"""Policies by name, for scripts.

Names: ``ga-mpc``, ``mppi``, ``pure-pursuit``, ``ppo`` (the shipped model), and
``ppo:PATH`` / ``sac:PATH`` (any SB3 zip).

A dict from name to factory; ``"algo:PATH"`` strings are parsed here and nowhere else.
"""

from __future__ import annotations

from collections.abc import Callable

from planners.base import Policy
from planners.context import PolicyContext


def _ga_mpc(context: PolicyContext) -> Policy:
    from planners.ga_mpc import GaMpcPolicy

    return GaMpcPolicy(context)


def _mppi(context: PolicyContext) -> Policy:
    from planners.mppi import MppiPolicy

    return MppiPolicy(context)


def _pure_pursuit(context: PolicyContext) -> Policy:
    from planners.pure_pursuit import PurePursuitPolicy

    return PurePursuitPolicy(context)


def _shipped_ppo(context: PolicyContext) -> Policy:
    from planners.rl.sb3 import Sb3Policy, shipped_model_path

    return Sb3Policy.load(shipped_model_path(), context, algorithm="ppo")


POLICIES: dict[str, Callable[[PolicyContext], Policy]] = {
    "ga-mpc": _ga_mpc,
    "mppi": _mppi,
    "pure-pursuit": _pure_pursuit,
    "ppo": _shipped_ppo,
}
RL_ALGORITHMS = ("ppo", "sac")


def policy_names() -> list[str]:
    """Names accepted by :func:`make_policy` (plus ``ppo:PATH`` and ``sac:PATH``)."""
    return [*POLICIES, *(f"{a}:PATH" for a in RL_ALGORITHMS)]


def validate_policy_name(name: str) -> None:
    """Raise ValueError naming the allowed policies when ``name`` is not one of them."""
    algo, sep, path = name.partition(":")
    if name in POLICIES or (sep and algo in RL_ALGORITHMS and path):
        return
    raise ValueError(f"policy must be one of {policy_names()}, got {name!r}")


def make_policy(name: str, context: PolicyContext) -> Policy:
    """Build the policy called ``name`` from what the env makes public."""
    validate_policy_name(name)
    if name in POLICIES:
        return POLICIES[name](context)
    algo, _, path = name.partition(":")
    from planners.rl.sb3 import Sb3Policy

    return Sb3Policy.load(path, context, algorithm=algo)
