"""The critic network, Eqs. (11)-(16) of Liang et al. (2023).

    r     = z1^T Q z1 + u^T R u                       instantaneous cost (scalar)
    V_hat = Wc^T phi_c(z1)                            Wc in R^N (V is a scalar)
    K     = (d phi_c / d z1) z1' - gamma phi_c       gradient of e_c w.r.t. Wc
    e_c   = r + V_hat' - gamma V_hat = r + Wc^T K    temporal-difference error
    Wc'   = -kc1 e_c K - kc2 Wc

The paper prints K = gamma phi_c + (d phi_c / d xc) xc'; the sign used here is the one
that makes Wc' a gradient step on e_c^2 / 2 (docs/method.md, open choice 3). The compiled
functions are the implementation the controller's step calls.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._buffers import BufferArray, storage
from .rbf import GaussianRbf


@njit(cache=True)
def critic_cost(z1, u, Q, R):
    """r = z1^T Q z1 + u^T R u, with Q and R diagonal (vectors)."""
    r = 0.0
    for j in range(z1.shape[0]):
        r += Q[j] * z1[j] * z1[j] + R[j] * u[j] * u[j]
    return r


@njit(cache=True)
def critic_evaluate(Wc, phi, jac, z1_dot, gamma, K):
    """V_hat = Wc^T phi and K = jac z1' - gamma phi (into K); returns V_hat."""
    value = 0.0
    for i in range(phi.shape[0]):
        acc = 0.0
        for k in range(z1_dot.shape[0]):
            acc += jac[i, k] * z1_dot[k]
        K[i] = acc - gamma * phi[i]
        value += Wc[i] * phi[i]
    return value


@njit(cache=True)
def critic_td_error(Wc, r, K):
    """e_c = r + Wc^T K."""
    e = r
    for i in range(K.shape[0]):
        e += Wc[i] * K[i]
    return e


@njit(cache=True)
def critic_update(Wc, r, K, kc1, kc2, dt):
    """Wc += dt (-kc1 e_c K - kc2 Wc): Eq. (16), explicit Euler, in place; returns e_c
    and ||Wc||^2 of the updated weights."""
    e_c = critic_td_error(Wc, r, K)
    wc2 = 0.0
    for i in range(Wc.shape[0]):
        w = Wc[i] + dt * (-kc1 * e_c * K[i] - kc2 * Wc[i])
        Wc[i] = w
        wc2 += w * w
    return e_c, wc2


@njit(cache=True)
def critic_evaluate_per_joint(Wc, phi, jac, z1_dot, gamma, K, V):
    """One critic per joint on the same RBF layer (the paper's Wc = zeros(N, m)):
    V_j = Wc[:, j]^T phi into V and the shared K = jac z1' - gamma phi; returns sum_j V_j."""
    n_nodes, nv = Wc.shape
    for i in range(n_nodes):
        acc = 0.0
        for k in range(z1_dot.shape[0]):
            acc += jac[i, k] * z1_dot[k]
        K[i] = acc - gamma * phi[i]
    total = 0.0
    for j in range(nv):
        acc = 0.0
        for i in range(n_nodes):
            acc += Wc[i, j] * phi[i]
        V[j] = acc
        total += acc
    return total


@njit(cache=True)
def critic_update_per_joint(Wc, z1, u, Q, R, K, kc1, kc2, dt):
    """Per joint j, on r_j = Q_j z1_j^2 + R_j u_j^2 (their sum is the scalar critic's r):
    e_j = r_j + Wc[:, j]^T K, Wc[:, j] += dt (-kc1 e_j K - kc2 Wc[:, j])."""
    n_nodes, nv = Wc.shape
    for j in range(nv):
        e = Q[j] * z1[j] * z1[j] + R[j] * u[j] * u[j]
        for i in range(n_nodes):
            e += Wc[i, j] * K[i]
        for i in range(n_nodes):
            Wc[i, j] += dt * (-kc1 * e * K[i] - kc2 * Wc[i, j])


class Critic:
    """The scalar critic (``Wc`` of shape (N,)) or one critic per joint (``Wc`` of shape
    (N, m), ``per_joint=True``): its equations one at a time, for inspection and tests."""

    Wc = BufferArray()  # (N,) or (N, m), in the controller's state buffer when given one

    def __init__(
        self,
        rbf: GaussianRbf,
        Q: np.ndarray,
        R: np.ndarray,
        gamma: float,
        kc1: float,
        kc2: float,
        buffer: np.ndarray | None = None,
        per_joint: bool = False,
    ) -> None:
        self.rbf = rbf
        self.per_joint = per_joint
        self.Q = np.asarray(Q, dtype=float)
        self.R = np.asarray(R, dtype=float)
        self.gamma = float(gamma)
        self.kc1 = float(kc1)
        self.kc2 = float(kc2)
        shape = (rbf.n_nodes, len(self.Q)) if per_joint else (rbf.n_nodes,)
        self.Wc = storage(buffer, shape)

    def reset(self) -> None:
        self.Wc[...] = 0.0

    def cost(self, z1: np.ndarray, u: np.ndarray) -> float:
        """r = z1^T Q z1 + u^T R u (Q, R diagonal, stored as vectors)."""
        return float(critic_cost(np.asarray(z1, float), np.asarray(u, float), self.Q, self.R))

    def evaluate(self, z1: np.ndarray, z1_dot: np.ndarray) -> tuple[float | np.ndarray, np.ndarray]:
        """V_hat (per joint: the vector of V_j) and K at the current error and error rate."""
        phi, jac = self.rbf.value_and_jacobian(z1)
        K = np.empty(self.rbf.n_nodes)
        z1_dot = np.asarray(z1_dot, float)
        if self.per_joint:
            V = np.empty(self.Wc.shape[1])
            critic_evaluate_per_joint(self.Wc, phi, jac, z1_dot, self.gamma, K, V)
            return V, K
        value = critic_evaluate(self.Wc, phi, jac, z1_dot, self.gamma, K)
        return float(value), K

    def td_error(self, r: float, K: np.ndarray) -> float:
        """e_c = r + Wc^T K."""
        return float(critic_td_error(self.Wc, float(r), K))

    def update(self, r: float, K: np.ndarray, dt: float) -> float:
        """Advance Wc over one control period (explicit Euler); returns e_c."""
        return float(critic_update(self.Wc, float(r), K, self.kc1, self.kc2, dt)[0])
