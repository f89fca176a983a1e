"""Controllers for ga-drive behind one protocol: GA-MPC, MPPI, pure pursuit, SB3 policies."""

from __future__ import annotations

from ga_drive_env._version import __version__
from planners.base import Plan, Policy, SupportsPlan
from planners.context import PolicyContext
from planners.registry import PolicySpec, make_policy, parse_policy_spec, policy_names

__all__ = ["Plan", "Policy", "PolicyContext", "PolicySpec", "SupportsPlan", "make_policy",
           "parse_policy_spec", "policy_names", "__version__"]
