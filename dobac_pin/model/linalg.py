"""Compiled linear algebra on Pinocchio's mass matrices: no allocation, called every tick.

``pin.crba`` fills the upper triangle of M(q) only; these functions read that triangle.
"""

from __future__ import annotations

import numpy as np
from numba import njit

# Outcomes of spd_solve.
SOLVED, NOT_POSITIVE_DEFINITE, NOT_FINITE = 0, 1, 2


@njit(cache=True)
def symmetrized(upper):
    """A copy of the matrix with its lower triangle mirrored from the upper one."""
    out = upper.copy()
    n = out.shape[0]
    for i in range(n):
        for j in range(i):
            out[i, j] = out[j, i]
    return out


@njit(cache=True, inline="always")
def upper_matvec(upper, x, out):
    """out = A x for the symmetric A given by its upper triangle (pin.crba's output):
    row i's sum over j in order, A[i, j] read as upper[j, i] below the diagonal (two
    loops, no test per entry; inlined where it is called)."""
    n = x.shape[0]
    for i in range(n):
        acc = 0.0
        for j in range(i):
            acc += upper[j, i] * x[j]
        for j in range(i, n):
            acc += upper[i, j] * x[j]
        out[i] = acc


@njit(cache=True, inline="always")
def spd_solve(upper, b, L, x):
    """Solve A x = b for a symmetric positive definite A given by its upper triangle
    (pin.crba's output), by Cholesky A = L L^T into the work matrix L; in place.

    Returns SOLVED, NOT_FINITE (b or A has a NaN or inf; x undefined) or
    NOT_POSITIVE_DEFINITE (a pivot <= 0: a mass matrix that is singular, i.e. a
    degenerate model; x undefined).
    """
    n = b.shape[0]
    for i in range(n):
        if not np.isfinite(b[i]):
            return NOT_FINITE
        for j in range(i, n):
            if not np.isfinite(upper[i, j]):
                return NOT_FINITE
    for j in range(n):
        d = upper[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if not d > 0.0:
            return NOT_POSITIVE_DEFINITE
        d = np.sqrt(d)
        L[j, j] = d
        for i in range(j + 1, n):
            acc = upper[j, i]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            L[i, j] = acc / d
    for i in range(n):  # L y = b
        acc = b[i]
        for k in range(i):
            acc -= L[i, k] * x[k]
        x[i] = acc / L[i, i]
    for i in range(n - 1, -1, -1):  # L^T x = y
        acc = x[i]
        for k in range(i + 1, n):
            acc -= L[k, i] * x[k]
        x[i] = acc / L[i, i]
    return SOLVED


def symmetrize(upper: np.ndarray) -> np.ndarray:
    """Full symmetric matrix from the upper triangle that crba/computeMinverse fill."""
    return symmetrized(upper)
