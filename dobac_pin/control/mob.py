"""Computed torque with the generalised-momentum disturbance observer (De Luca and
Mattone, ICRA 2003; Haddadin, De Luca and Albu-Schaeffer, IEEE T-RO 33(6), 2017).

For M(q) v' + C(q, v) v + G(q) = tau + tau_ext, the generalised momentum p = M v obeys
p' = tau + C^T v - G + tau_ext (since M' = C + C^T), so the residual

    r = K_O (p - p(0) - integral_0^t (tau + C^T v - G + r) ds),    K_O = k I

obeys r' = K_O (tau_ext - r): a first-order filter of the unknown joint torque, needing
neither the acceleration nor the inverse of M. Here tau is the torque the controller
applied (its u after its own saturation) and M, C, G are the nominal model's; tau_ext
then lumps friction, the disturbance and every model error as a joint torque.

The observer runs in a discrete form that differences M instead of forming C: with
C^T v = M' v - C v, the integrand is tau - h + M' v + tau_ext with h = C v + G, and the
integral of M' v over a control period is (M_k - M_{k-1}) v_k, so that

    p_int_k = p_int_{k-1} + dt (tau_{k-1} - h_{k-1} + r_{k-1}) + (M_k - M_{k-1}) v_k,
    r_k     = K_O (M_k v_k - p_int_k)

needs of the nominal model only this tick's M (``pin.crba``, which every tick has) and
h (``pin.nonLinearEffects``, one recursive pass), not the Coriolis matrix and the
gravity apart (twice the cost). It is the continuous form to first order in dt, as the
Euler step of the integral is; ``reset`` starts it at p(0) = M(q0) v0, so r(0) = 0.

The law is computed torque with the residual as feed-forward, u = M w + h - r; in the
law's terms f_hat = 0 and xi_hat = M^-1 (r - h) [rad/s^2], the estimate of f + d.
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
X_TERMS, X_P_INT, X_R, X_RHS, X_M_PREV = range(5)  # own state (see mob_layouts)


def mob_layouts(nv: int) -> tuple[Layout, Layout]:
    """The own parameters and state of the momentum observer (P_* and X_* order)."""
    params = Layout((("K_O", 1),))
    state = Layout(
        (
            ("terms", (1, nv)),  # h(q, v) = C(q, v) v + G(q) [N m], written by model_terms
            ("p_int", nv),  # p(0) + integral (tau + C^T v - G + r) dt [N m s]
            ("r", nv),
            ("rhs", nv),  # scratch
            ("M_prev", (nv, nv)),  # the last tick's nominal M (its upper triangle)
        )
    )
    return params, state


@njit(cache=True)
def estimate(P, X, v, M):
    """p_int += (M - M_prev) v, r = K_O (M v - p_int), f_hat = 0 and
    xi_hat = M^-1 (r - h); M_prev = M (upper triangles, as pin.crba fills them)."""
    nv = v.shape[0]
    hp = law_params_size(nv)
    hx = hp + N_P
    k_o = field(P, P, hp, P_KO, 1)[0]
    h = field(X, P, hx, X_TERMS, nv)
    p_int, r = field(X, P, hx, X_P_INT, nv), field(X, P, hx, X_R, nv)
    rhs, M_prev = field(X, P, hx, X_RHS, nv), field2(X, P, hx, X_M_PREV, nv, nv)
    for i in range(nv):  # the integral of M' v over the last period: (M - M_prev) v
        acc = 0.0
        for k in range(nv):
            a, b = (i, k) if i <= k else (k, i)
            acc += (M[a, b] - M_prev[a, b]) * v[k]
        p_int[i] += acc
    for i in range(nv):
        for k in range(i, nv):
            M_prev[i, k] = M[i, k]
    upper_matvec(M, v, rhs)  # p = M v
    for i in range(nv):
        r[i] = k_o * (rhs[i] - p_int[i])
        rhs[i] = r[i] - h[i]
    solve_nominal(M, rhs, X, out_block(X, XI_HAT, nv))
    out_block(X, F_HAT, nv)[:] = 0.0


@njit(cache=True)
def observe(P, X, v):
    """p_int += dt (tau - h + r), tau the applied torque (after saturation)."""
    nv = v.shape[0]
    hx = law_params_size(nv) + N_P
    dt = period(P)
    h = field(X, P, hx, X_TERMS, nv)
    p_int, r = field(X, P, hx, X_P_INT, nv), field(X, P, hx, X_R, nv)
    tau = out_block(X, U, nv)
    for i in range(nv):
        p_int[i] += dt * (tau[i] - h[i] + r[i])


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
    terms_rows = 1  # h(q, v)
    terms_algorithm = "nonLinearEffects"  # model_terms: h(q, v) into row 0
    gains_class = MobGains

    def __init__(self, arm: Arm, law: LawConfig, gains: MobGains | None = None) -> None:
        gains = MobGains() if gains is None else gains
        params, state = mob_layouts(arm.nv)
        values = {"K_O": gains.momentum_observer_gain}
        super().__init__(arm, law, gains, params, state, values)

    def model_terms(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Row 0: the nominal h(q, v) = C(q, v) v + G(q) [N m] (pin.nonLinearEffects)."""
        self.terms[0] = pin.nonLinearEffects(self.model, self.data, q, v)
        return self.terms

    def reset(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Clear the observer and start its integral at p(0) = M(q0) v0 and its M_prev at
        M(q0), so that r(0) = 0 exactly (the first tick computes M v by the same crba and
        product, and M - M_prev is zero)."""
        super().reset(t, q, v)
        self.X[self._own_state_at :] = 0.0
        M = pin.crba(self.model, self.data, q)
        upper_matvec(M, np.asarray(v, dtype=float), self.own_state("p_int"))
        self.own_state("M_prev")[...] = np.triu(M)

    @property
    def residual(self) -> np.ndarray:
        """The last tick's residual r [N m], the estimate of the unknown joint torque."""
        return self.own_state("r").copy()
