"""The actor network and its composite update, Eqs. (5), (17) and (22) of Liang et al. (2023).

    f_hat = Wa^T phi_a(xa),   xa = [q; v],   Wa in R^{N x m}
    Wa'   = -ka1 phi_a (K_V * V_hat + Wa^T phi_a)^T - ka2 Wa - ka3 phi_a x2_tilde^T

``K_V * V_hat`` is the element-wise product of the vector K_V in R^m with the scalar critic
value. The first term pulls f_hat towards -K_V V_hat (the critic's push), the second is
leakage, the third descends the serial-parallel model's error x2_tilde.
"""

from __future__ import annotations

import numpy as np

from .rbf import GaussianRbf


class Actor:
    def __init__(
        self, rbf: GaussianRbf, nv: int, ka1: float, ka2: float, ka3: float, K_V: np.ndarray
    ) -> None:
        self.rbf = rbf
        self.nv = nv
        self.ka1 = float(ka1)
        self.ka2 = float(ka2)
        self.ka3 = float(ka3)
        self.K_V = np.broadcast_to(np.asarray(K_V, dtype=float), (nv,)).copy()
        self.Wa = np.zeros((rbf.n_nodes, nv))

    def reset(self) -> None:
        self.Wa = np.zeros((self.rbf.n_nodes, self.nv))

    def features(self, xa: np.ndarray) -> np.ndarray:
        return self.rbf(xa)

    def output(self, phi: np.ndarray) -> np.ndarray:
        """f_hat = Wa^T phi_a."""
        return self.Wa.T @ phi

    def update(self, phi: np.ndarray, value: float, x2_tilde: np.ndarray, dt: float) -> None:
        """Advance Wa over one control period (explicit Euler), Eq. (22)."""
        e_a = self.K_V * value + self.Wa.T @ phi
        self.Wa += dt * (
            -self.ka1 * np.outer(phi, e_a) - self.ka2 * self.Wa - self.ka3 * np.outer(phi, x2_tilde)
        )
