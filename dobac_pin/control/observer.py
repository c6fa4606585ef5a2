"""Adaptive neural disturbance observer, Eq. (7) of Liang et al. (2023).

    h'     = -a (h + a v) - a (f_hat + g u)
    xi_hat =  h + a v

xi_hat estimates the lumped residual xi = (f + d) - f_hat the actor has not learned.
Substituting v' = g u + f + d shows xi_hat' = a (f + d - f_hat - xi_hat): a first-order
filter of bandwidth ``a`` [1/s] on the unknown term, which is what the tests check.
The compiled functions are the implementation the controller's step calls.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._buffers import BufferArray, storage


@njit(cache=True)
def observer_estimate(h, v, a, xi_hat):
    """xi_hat = h + a v, written into xi_hat."""
    for j in range(h.shape[0]):
        xi_hat[j] = h[j] + a * v[j]


@njit(cache=True)
def observer_update(h, v, f_hat, gu, a, dt):
    """h += dt (-a (h + a v) - a (f_hat + g u)): Eq. (7), explicit Euler, in place."""
    for j in range(h.shape[0]):
        h[j] += dt * (-a * (h[j] + a * v[j]) - a * (f_hat[j] + gu[j]))


class DisturbanceObserver:
    h = BufferArray()  # (m,), in the controller's state buffer when given one

    def __init__(self, a: float, nv: int, buffer: np.ndarray | None = None) -> None:
        self.a = float(a)
        self.h = storage(buffer, (nv,))

    def reset(self, v0: np.ndarray) -> None:
        """Start with xi_hat = 0: h = -a v0."""
        self.h = -self.a * np.asarray(v0, dtype=float)

    def estimate(self, v: np.ndarray) -> np.ndarray:
        """xi_hat = h + a v."""
        out = np.empty_like(self.h)
        observer_estimate(self.h, np.asarray(v, dtype=float), self.a, out)
        return out

    def update(self, v: np.ndarray, f_hat: np.ndarray, gu: np.ndarray, dt: float) -> None:
        """Advance h over one control period (explicit Euler), Eq. (7)."""
        observer_update(self.h, *(np.asarray(x, dtype=float) for x in (v, f_hat, gu)), self.a, dt)
