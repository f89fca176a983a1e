"""Numba kernels: pure functions over float64 arrays and NamedTuples of scalars.

Every kernel also runs with ``NUMBA_DISABLE_JIT=1``.
"""
