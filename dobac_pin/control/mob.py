"""Computed torque with the generalised-momentum disturbance observer (De Luca and
Mattone, ICRA 2003; Haddadin, De Luca and Albu-Schaeffer, IEEE T-RO 33(6), 2017).

For M(q) v' + C(q, v) v + G(q) = tau + tau_ext, the generalised momentum p = M v obeys
p' = tau + C^T v - G + tau_ext (since M' = C + C^T), so the residual

    r = K_O (p - p(0) - integral_0^t (tau + C^T v - G + r) ds),    K_O = k I

obeys r' = K_O (tau_ext - r): a first-order filter of the unknown joint torque, needing
neither the acceleration nor the inverse of M. Here tau is the torque the controller
applied (its u after its own saturation) and M, C, G are the nominal model's
(``pin.crba``, ``pin.computeCoriolisMatrix``, ``pin.computeGeneralizedGravity``);
tau_ext then lumps friction, the disturbance and every model error as a joint torque.
The integral advances by explicit Euler over each control period, from this tick's
values, as the other controllers' observers do; ``reset`` starts it at p(0), so r(0) = 0.

The law is computed torque with the residual as feed-forward, u = M w + h - r with
h = C v + G computed here from the same terms (no nonLinearEffects call); in the law's
terms f_hat = 0 and xi_hat = M^-1 (r - h) [rad/s^2], the estimate of f + d.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numba import njit

from ..model.arm import Arm
from ..model.linalg import upper_matvec
from .base import TrackingController
from .config import EULER_BOUND, LawConfig
from .gains import Gains, gain
from .law import begin, finish, period, solve_nominal
from .layout import F_HAT, XI_HAT, Layout, U, field, field2, law_params_size, out_block


@dataclass(frozen=True)
class MobGains(Gains):
    """The momentum observer's one gain, K_O = k I."""

    momentum_observer_gain: float = gain(
        80.0,
        unit="1/s",
        meaning="K_O = k I: the bandwidth of the residual r' = K_O (tau_ext - r)",
        rule="2 (k1 + k2) (80 /s at the default law), as dob's observer",
        check="positive",
        search=(10.0, 400.0),
        log=True,
        stable=(0.0, 4000.0),
        stable_note=EULER_BOUND,
    )

    @classmethod
    def for_arm(cls, arm, law: LawConfig) -> MobGains:
        """K_O = 2 (k1 + k2): a residual twice as fast as the law it feeds."""
        return cls(momentum_observer_gain=2.0 * law.bandwidth)


P_KO, N_P = range(2)  # own parameters: the observer gain K_O [1/s]
X_TERMS, X_P_INT, X_R, X_H, X_RHS = range(5)  # own state (see mob_layouts)


def mob_layouts(nv: int) -> tuple[Layout, Layout]:
    """The own parameters and state of the momentum observer (P_* and X_* order)."""
    params = Layout((("K_O", 1),))
    state = Layout(
        (
            ("terms", (nv + 1, nv)),  # C(q, v) (nv rows) and G(q), written by model_terms
            ("p_int", nv),  # p(0) + integral (tau + C^T v - G + r) dt [N m s]
            ("r", nv),
            ("h", nv),
            ("rhs", nv),  # this tick's residual, C v + G, scratch
        )
    )
    return params, state


@njit(cache=True)
def estimate(P, X, v, M):
    """r = K_O (M v - p_int), h = C v + G, f_hat = 0 and xi_hat = M^-1 (r - h)."""
    nv = v.shape[0]
    hp = law_params_size(nv)
    hx = hp + N_P
    k_o = field(P, P, hp, P_KO, 1)[0]
    terms = field2(X, P, hx, X_TERMS, nv + 1, nv)
    p_int, r = field(X, P, hx, X_P_INT, nv), field(X, P, hx, X_R, nv)
    h, rhs = field(X, P, hx, X_H, nv), field(X, P, hx, X_RHS, nv)
    upper_matvec(M, v, rhs)  # p = M v
    for i in range(nv):
        r[i] = k_o * (rhs[i] - p_int[i])
        acc = terms[nv, i]
        for k in range(nv):
            acc += terms[i, k] * v[k]
        h[i] = acc
        rhs[i] = r[i] - h[i]
    solve_nominal(M, rhs, X, out_block(X, XI_HAT, nv))
    out_block(X, F_HAT, nv)[:] = 0.0


@njit(cache=True)
def observe(P, X, v):
    """p_int += dt (tau + C^T v - G + r), tau the applied torque (after saturation)."""
    nv = v.shape[0]
    hx = law_params_size(nv) + N_P
    dt = period(P)
    terms = field2(X, P, hx, X_TERMS, nv + 1, nv)
    p_int, r = field(X, P, hx, X_P_INT, nv), field(X, P, hx, X_R, nv)
    tau = out_block(X, U, nv)
    for i in range(nv):
        ctv = 0.0
        for k in range(nv):
            ctv += terms[k, i] * v[k]
        p_int[i] += dt * (tau[i] + ctv - terms[nv, i] + r[i])


@njit(cache=True)
def step(P, X, q, v, s, s_dot, s_ddot, M):
    """One tick: computed torque with the momentum residual, then the observer's Euler step."""
    begin(P, X, q, v, s, s_dot, s_ddot)
    estimate(P, X, v, M)
    finish(P, X, M)
    observe(P, X, v)


class MomentumObserverController(TrackingController):
    """Computed torque plus the generalised-momentum observer (``mob``),
    K_O = ``momentum_observer_gain`` I."""

    name = "mob"
    kernel = staticmethod(step)
    terms_rows = 0  # set per instance: nv + 1 rows (C and G)
    gains_class = MobGains

    def __init__(self, arm: Arm, law: LawConfig, gains: MobGains | None = None) -> None:
        gains = MobGains() if gains is None else gains
        self.terms_rows = arm.nv + 1
        params, state = mob_layouts(arm.nv)
        values = {"K_O": gains.momentum_observer_gain}
        super().__init__(arm, law, gains, params, state, values)

    def model_terms(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Rows 0..nv-1: the nominal C(q, v); row nv: the nominal G(q) [N m]."""
        terms, nv = self.terms, self.nv
        terms[:nv] = pin.computeCoriolisMatrix(self.model, self.data, q, v)
        terms[nv] = pin.computeGeneralizedGravity(self.model, self.data, q)
        return terms

    def reset(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Clear the observer and start its integral at p(0) = M(q0) v0, so that r(0) = 0
        exactly (the first tick computes M v by the same crba and product)."""
        super().reset(t, q, v)
        self.X[self._own_state_at :] = 0.0
        M = pin.crba(self.model, self.data, q)
        upper_matvec(M, np.asarray(v, dtype=float), self.own_state("p_int"))

    @property
    def residual(self) -> np.ndarray:
        """The last tick's residual r [N m], the estimate of the unknown joint torque."""
        return self.own_state("r").copy()
