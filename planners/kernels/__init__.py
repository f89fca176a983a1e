"""Numba kernels of the sampling planners: planner model, population cost, GA operators."""
