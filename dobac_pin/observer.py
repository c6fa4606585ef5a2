"""Adaptive neural disturbance observer, Eq. (7) of Liang et al. (2023).

    h'     = -a (h + a v) - a (f_hat + g u)
    xi_hat =  h + a v

xi_hat estimates the lumped residual xi = (f + d) - f_hat the actor has not learned.
Substituting v' = g u + f + d shows xi_hat' = a (f + d - f_hat - xi_hat): a first-order
filter of bandwidth ``a`` [1/s] on the unknown term, which is what the tests check.
"""

from __future__ import annotations

import numpy as np


class DisturbanceObserver:
    def __init__(self, a: float, nv: int) -> None:
        self.a = float(a)
        self.h = np.zeros(nv)

    def reset(self, v0: np.ndarray) -> None:
        """Start with xi_hat = 0: h = -a v0."""
        self.h = -self.a * np.asarray(v0, dtype=float)

    def estimate(self, v: np.ndarray) -> np.ndarray:
        """xi_hat = h + a v."""
        return self.h + self.a * v

    def update(self, v: np.ndarray, f_hat: np.ndarray, gu: np.ndarray, dt: float) -> None:
        """Advance h over one control period (explicit Euler), Eq. (7)."""
        a = self.a
        self.h += dt * (-a * (self.h + a * v) - a * (f_hat + gu))
