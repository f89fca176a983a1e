"""Symmetric banded systems for the smoothing spline: LDL^T, solve, trace of A^-1 G (numba).

Written out rather than taken from LAPACK because the dense and banded LAPACK drivers run on
OpenBLAS threads, which on a loaded machine (an RL run on both cores) took 40 times longer
than one thread (a 491 x 491 generalised eigenproblem: 8.5 s against 0.2 s, measured); these
loops are O(M p^2) on one core. The band is stored as ``ab[i, k] = A[i, i + k]``,
``k = 0..p``.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def ldl_banded(ab, lower, diag):
    """Factor a symmetric positive definite band matrix ``A = L D L^T``.

    Args:
        ab: (M, p + 1) upper band of A.
        lower: (M, p + 1) written with ``lower[i, k] = L[i + k, i]`` (``lower[i, 0] = 1``).
        diag: (M,) written with D.
    """
    m, width = ab.shape
    p = width - 1
    for i in range(m):
        d = ab[i, 0]
        for k in range(1, p + 1):  # columns i - k
            j = i - k
            if j < 0:
                break
            d -= lower[j, k] * lower[j, k] * diag[j]
        diag[i] = d
        lower[i, 0] = 1.0
        for k in range(1, p + 1):  # rows i + k
            r = i + k
            if r >= m:
                lower[i, k] = 0.0
                continue
            v = ab[i, k]
            for q in range(1, p + 1 - k):  # common columns j = i - q
                j = i - q
                if j < 0:
                    break
                v -= lower[j, q + k] * lower[j, q] * diag[j]
            lower[i, k] = v / d


@njit(cache=True)
def solve_ldl_banded(lower, diag, rhs, out):
    """Solve ``L D L^T x = rhs`` (M, c) with the factors of :func:`ldl_banded` into ``out``."""
    m, width = lower.shape
    p = width - 1
    for c in range(rhs.shape[1]):
        for i in range(m):
            v = rhs[i, c]
            for k in range(1, p + 1):
                j = i - k
                if j < 0:
                    break
                v -= lower[j, k] * out[j, c]
            out[i, c] = v
        for i in range(m):
            out[i, c] /= diag[i]
        for i in range(m - 1, -1, -1):
            v = out[i, c]
            for k in range(1, p + 1):
                r = i + k
                if r >= m:
                    break
                v -= lower[i, k] * out[r, c]
            out[i, c] = v


@njit(cache=True)
def trace_inverse_product(lower, diag, gb):
    """``trace(A^-1 G)`` for band matrices A (factored) and G (upper band ``gb``), O(M p^2).

    The band of ``Z = A^-1`` is all the trace needs; it follows from the factors by the
    recursion ``Z = D^-1 L^-1 + (I - L^T) Z`` (Hutchinson and de Hoog, 1985), rows from the
    last up.
    """
    m, width = lower.shape
    p = width - 1
    z = np.zeros((m, width))  # z[i, k] = Z[i, i + k]
    total = 0.0
    for i in range(m - 1, -1, -1):
        for k in range(p, -1, -1):  # Z[i, i + k], off-diagonals first
            j = i + k
            if j >= m:
                continue
            v = 1.0 / diag[i] if k == 0 else 0.0
            for q in range(1, p + 1):  # rows r = i + q of L below i
                r = i + q
                if r >= m:
                    break
                # Z[r, j] by symmetry from the band of the row with the smaller index
                zrj = z[r, j - r] if j >= r else z[j, r - j]
                v -= lower[i, q] * zrj
            z[i, k] = v
            total += v * gb[i, k] * (1.0 if k == 0 else 2.0)
    return total
