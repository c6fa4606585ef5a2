"""Serial-parallel estimation model, Eq. (20) of Liang et al. (2023).

    x2_hat' = g u + f_hat + xi_hat - beta x2_tilde,    x2_tilde = x2_hat - v

x2_tilde is the modelling error that drives the composite actor update (Eq. 22): with
v' = g u + f + d it obeys x2_tilde' = -beta x2_tilde + (f_hat + xi_hat - f - d), so in
steady state x2_tilde ~ (f_hat + xi_hat - f - d) / beta.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._buffers import BufferArray, storage


@njit(cache=True)
def estimator_update(x2_hat, v, gu, lumped_hat, beta, dt):
    """x2_hat += dt (g u + lumped_hat - beta (x2_hat - v)): Eq. (20), explicit Euler."""
    for j in range(x2_hat.shape[0]):
        x2_hat[j] += dt * (gu[j] + lumped_hat[j] - beta * (x2_hat[j] - v[j]))


class SerialParallelEstimator:
    x2_hat = BufferArray()  # (m,), in the controller's state buffer when given one

    def __init__(self, beta: float, nv: int, buffer: np.ndarray | None = None) -> None:
        self.beta = float(beta)
        self.x2_hat = storage(buffer, (nv,))

    def reset(self, v0: np.ndarray) -> None:
        self.x2_hat = np.asarray(v0, dtype=float).copy()

    def error(self, v: np.ndarray) -> np.ndarray:
        """x2_tilde = x2_hat - v."""
        return self.x2_hat - v

    def update(self, v: np.ndarray, gu: np.ndarray, lumped_hat: np.ndarray, dt: float) -> None:
        """Advance x2_hat over one control period (explicit Euler), Eq. (20)."""
        estimator_update(
            self.x2_hat, *(np.asarray(x, dtype=float) for x in (v, gu, lumped_hat)), self.beta, dt
        )
