"""Computed torque with the nominal model: the standard model-based baseline.

    u = M(q) w + h(q, v),    w = yr'' - k1 z1' - k2 z2,    h = C(q, v) v + G(q)

with M and h those of the controller's nominal URDF (``pin.crba``, ``pin.nonLinearEffects``).
h is everything the nominal model knows beyond M; friction, a disturbance, a payload and
inertia errors stay uncompensated, which is what this baseline measures.

In the law's terms (:mod:`dobac_pin.control.law`) the estimate of the lumped term is

    f_hat = 0,    xi_hat = -M^-1 h

since f + d := v' - M^-1 tau is exactly -M^-1 h on a plant that is the nominal model:
the law then gives g u = w + M^-1 h and u = M g u = M w + h (to rounding), saturated and
corrected for anti-windup as every controller is.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numba import njit

from ..model.arm import Arm
from .base import TrackingController
from .config import LawConfig
from .gains import Gains
from .law import begin, finish, solve_nominal
from .layout import F_HAT, XI_HAT, Layout, field, law_params_size, out_block


@dataclass(frozen=True)
class CtcGains(Gains):
    """Computed torque has no gains of its own (k1, k2 are the law's)."""


X_TERMS = 0  # the one state field: the nominal h(q, v), written by model_terms


@njit(cache=True)
def estimate(P, X, M):
    """f_hat = 0, xi_hat = -M^-1 h [rad/s^2], h the nominal C v + G [N m] in the terms."""
    nv = M.shape[0]
    h = field(X, P, law_params_size(nv), X_TERMS, nv)
    xi_hat = out_block(X, XI_HAT, nv)
    solve_nominal(M, h, X, xi_hat)
    for j in range(nv):
        xi_hat[j] = -xi_hat[j]
    out_block(X, F_HAT, nv)[:] = 0.0


@njit(cache=True)
def step(P, X, q, v, s, s_dot, s_ddot, M):
    """One tick of computed torque: u = M w + h, clipped at the nominal effort limits."""
    begin(P, X, q, v, s, s_dot, s_ddot)
    estimate(P, X, M)
    finish(P, X, M)


class ComputedTorqueController(TrackingController):
    """Computed torque (``ctc``): the law's command through the nominal inverse dynamics,
    u = M(q) w + h(q, v); no estimate of what the nominal model does not know."""

    name = "ctc"
    kernel = staticmethod(step)
    terms_rows = 1
    terms_algorithm = "nonLinearEffects"  # model_terms: h(q, v) into row 0
    gains_class = CtcGains

    def __init__(self, arm: Arm, law: LawConfig, gains: CtcGains | None = None) -> None:
        super().__init__(arm, law, gains, state=Layout((("terms", (1, arm.nv)),)))

    def model_terms(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Row 0: the nominal h(q, v) = C(q, v) v + G(q) [N m] (pin.nonLinearEffects)."""
        self.terms[0] = pin.nonLinearEffects(self.model, self.data, q, v)
        return self.terms
