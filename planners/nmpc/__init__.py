"""A gradient NMPC reference for GA-MPC: the same problem solved by IPOPT (optional extra).

GA-MPC's optimal-control problem (the planner model at 0.06 s, N = 20 steps of 0.12 s, the
rate bounds, eq:GA_cost1 with its bound and obstacle terms) transcribed by multiple shooting
in CasADi and solved by IPOPT, warm-started from the previous solution. Its purpose is to
measure how far the real-time planners are from the optimum of their own problem
(docs/optimality.md), not to drive in real time.

Modules: :mod:`planners.nmpc.model` (the model in CasADi), :mod:`planners.nmpc.cost` (the
cost and its smooth stand-ins), :mod:`planners.nmpc.problem` (the NLP and its solve),
:mod:`planners.nmpc.policy` (the policy). Only :mod:`planners.nmpc.config` is imported here,
so options validate without CasADi; the rest needs the ``nmpc`` extra
(``pip install -e ".[nmpc]"``).
"""

from planners.nmpc.config import NMPCConfig

__all__ = ["NMPCConfig"]
