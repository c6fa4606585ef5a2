"""The critic network, Eqs. (11)-(16) of Liang et al. (2023).

    r     = z1^T Q z1 + u^T R u                       instantaneous cost (scalar)
    V_hat = Wc^T phi_c(z1)                            Wc in R^N (V is a scalar)
    K     = (d phi_c / d z1) z1' - gamma phi_c       gradient of e_c w.r.t. Wc
    e_c   = r + V_hat' - gamma V_hat = r + Wc^T K    temporal-difference error
    Wc'   = -kc1 e_c K - kc2 Wc

The paper prints K = gamma phi_c + (d phi_c / d xc) xc'; the sign used here is the one
that makes Wc' a gradient step on e_c^2 / 2 (DOBAC.md Sec. 3, item 3).
"""

from __future__ import annotations

import numpy as np

from .rbf import GaussianRbf


class Critic:
    def __init__(
        self, rbf: GaussianRbf, Q: np.ndarray, R: np.ndarray, gamma: float, kc1: float, kc2: float
    ) -> None:
        self.rbf = rbf
        self.Q = np.asarray(Q, dtype=float)
        self.R = np.asarray(R, dtype=float)
        self.gamma = float(gamma)
        self.kc1 = float(kc1)
        self.kc2 = float(kc2)
        self.Wc = np.zeros(rbf.n_nodes)

    def reset(self) -> None:
        self.Wc = np.zeros(self.rbf.n_nodes)

    def cost(self, z1: np.ndarray, u: np.ndarray) -> float:
        """r = z1^T Q z1 + u^T R u (Q, R diagonal, stored as vectors)."""
        return float(z1 @ (self.Q * z1) + u @ (self.R * u))

    def evaluate(self, z1: np.ndarray, z1_dot: np.ndarray) -> tuple[float, np.ndarray]:
        """V_hat and K at the current error and error rate."""
        phi, jac = self.rbf.value_and_jacobian(z1)
        K = jac @ z1_dot - self.gamma * phi
        return float(self.Wc @ phi), K

    def td_error(self, r: float, K: np.ndarray) -> float:
        """e_c = r + Wc^T K."""
        return r + float(self.Wc @ K)

    def update(self, r: float, K: np.ndarray, dt: float) -> float:
        """Advance Wc over one control period (explicit Euler); returns e_c."""
        e_c = self.td_error(r, K)
        self.Wc += dt * (-self.kc1 * e_c * K - self.kc2 * self.Wc)
        return e_c
