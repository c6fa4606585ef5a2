"""The actor network and its composite update, Eqs. (5), (17) and (22) of Liang et al. (2023).

    f_hat = Wa^T phi_a(xa),   xa = [q; v],   Wa in R^{N x m}
    Wa'   = -ka1 phi_a (K_V * V_hat + Wa^T phi_a)^T - ka2 Wa - ka3 phi_a x2_tilde^T

``K_V * V_hat`` is the element-wise product of the vector K_V in R^m with the scalar critic
value. The first term pulls f_hat towards -K_V V_hat (the critic's push), the second is
leakage, the third descends the serial-parallel model's error x2_tilde. The compiled
functions are the implementation the controller's step calls.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._buffers import BufferArray, storage
from .rbf import GaussianRbf


@njit(cache=True)
def actor_output(Wa, phi, f_hat):
    """f_hat = Wa^T phi, written into f_hat."""
    n_nodes, nv = Wa.shape
    for j in range(nv):
        acc = 0.0
        for i in range(n_nodes):
            acc += Wa[i, j] * phi[i]
        f_hat[j] = acc


@njit(cache=True)
def actor_update(Wa, phi, f_hat, value, x2_tilde, K_V, ka1, ka2, ka3, dt, pull):
    """Wa += dt (-ka1 phi (K_V V + Wa^T phi)^T - ka2 Wa - ka3 phi x2_tilde^T): Eq. (22),
    with f_hat = Wa^T phi of the same Wa and phi (:func:`actor_output`) and ``pull`` (m,)
    scratch (it may be K_V itself: entry j is read before it is written); returns
    ||Wa||_F^2 of the updated weights (summed row after row)."""
    n_nodes, nv = Wa.shape
    for j in range(nv):
        pull[j] = ka1 * (K_V[j] * value + f_hat[j]) + ka3 * x2_tilde[j]  # e_a, x2_tilde
    wa2 = 0.0
    for i in range(n_nodes):
        for j in range(nv):
            w = Wa[i, j] + dt * (-phi[i] * pull[j] - ka2 * Wa[i, j])
            Wa[i, j] = w
            wa2 += w * w
    return wa2


class Actor:
    Wa = BufferArray()  # (N, m), in the controller's state buffer when given one

    def __init__(
        self,
        rbf: GaussianRbf,
        nv: int,
        ka1: float,
        ka2: float,
        ka3: float,
        K_V: np.ndarray,
        buffer: np.ndarray | None = None,
    ) -> None:
        self.rbf = rbf
        self.nv = nv
        self.ka1 = float(ka1)
        self.ka2 = float(ka2)
        self.ka3 = float(ka3)
        self.K_V = np.broadcast_to(np.asarray(K_V, dtype=float), (nv,)).copy()
        self.Wa = storage(buffer, (rbf.n_nodes, nv))

    def reset(self) -> None:
        self.Wa[...] = 0.0

    def features(self, xa: np.ndarray) -> np.ndarray:
        return self.rbf(xa)

    def output(self, phi: np.ndarray) -> np.ndarray:
        """f_hat = Wa^T phi_a."""
        out = np.empty(self.nv)
        actor_output(self.Wa, np.asarray(phi, float), out)
        return out

    def update(self, phi: np.ndarray, value: float, x2_tilde: np.ndarray, dt: float) -> None:
        """Advance Wa over one control period (explicit Euler), Eq. (22)."""
        phi = np.asarray(phi, float)
        actor_update(
            self.Wa,
            phi,
            self.output(phi),
            float(value),
            np.asarray(x2_tilde, float),
            self.K_V,
            self.ka1,
            self.ka2,
            self.ka3,
            dt,
            np.empty(self.nv),
        )
