"""Linear active disturbance rejection control (Gao, "Scaling and bandwidth-
parameterization based controller tuning", ACC 2003): one third-order extended state
observer (ESO) per joint, with the input gain b0 = M(q)^-1 of the nominal model.

Each joint's tracking error z1 = q - yr obeys z1'' = v' - s'' = (g u - s'') + z3 with
g u = b0 u the law's acceleration and z3 = f + d the lumped unknown term (everything
v' - M^-1 tau holds, gravity included). The ESO estimates (z1, z1', z3) from y = z1:

    e      = zhat1 - z1
    zhat1' = zhat2 - l1 e
    zhat2' = zhat3 + (g u - s'') - l2 e
    zhat3' = -l3 e,              (l1, l2, l3) = (3 w, 3 w^2, w^3),   w = bandwidth

which places the three poles of its error dynamics at -w (Gao's bandwidth
parametrisation). It runs on z1 rather than on q because z1 is continuous on every arm,
continuous joints included, and because the known reference then enters as the known
input s''. g u is the applied law acceleration (after saturation and anti-windup), and
the ESO advances by explicit Euler over each control period from this tick's values.

The law keeps the same measured feedback as every controller (w from the measured z1 and
z1', not from zhat1 and zhat2, as textbook ADRC would): the arena compares the estimate,
not the feedback. Its estimate is xi_hat = zhat3 at the start of the tick, f_hat = 0.
A run starts on its first tick after ``reset``: zhat1 = z1(0), zhat2 = z1'(0), zhat3 = 0,
taken from the very errors that tick computes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from ..model.arm import Arm
from .base import TrackingController
from .config import LawConfig
from .gains import Gains, gain
from .law import begin, finish, period
from .layout import (
    F_HAT,
    W_GU,
    W_Z1_DOT,
    XI_HAT,
    Z1,
    Layout,
    field,
    field2,
    law_params_size,
    out_block,
    work_block,
)


@dataclass(frozen=True)
class AdrcGains(Gains):
    """The ESO's one gain, its bandwidth w (Gao's parametrisation)."""

    bandwidth: float = gain(
        400.0,
        unit="1/s",
        meaning="ESO bandwidth w: the three poles of its error dynamics at -w",
        rule="min(10 (k1 + k2), 0.2 / dt) (400 /s at the default law; 320-590 /s "
        "measured best under realistic sensing)",
        check="positive",
        search=(50.0, 1500.0),
        log=True,
        stable=(0.0, 2000.0),
        stable_note="explicit Euler of the ESO: w dt well under 1 (at dt = 0.5 ms, "
        "w < 2000 /s); higher gains amplify measurement noise as w^3",
    )

    @classmethod
    def for_arm(cls, arm, law: LawConfig) -> AdrcGains:
        """w = 10 (k1 + k2): an ESO ten times as fast as the law, at most 0.2 / dt (its
        explicit Euler step stays accurate and the noise it passes bounded)."""
        return cls(bandwidth=min(10.0 * law.bandwidth, 0.2 / law.dt))


P_GAINS, N_P = range(2)  # own parameters: the ESO gains (l1, l2, l3)
X_Z, X_STARTED = range(2)  # own state: (zhat1, zhat2, zhat3) rows, and a started flag


def eso_gains(omega: float) -> tuple[float, float, float]:
    """(l1, l2, l3) = (3 w, 3 w^2, w^3): the ESO's error poles all at -w [1/s]."""
    return 3.0 * omega, 3.0 * omega**2, omega**3


@njit(cache=True)
def estimate(P, X, nv):
    """On the first tick after reset, zhat = (z1, z1', 0); then xi_hat = zhat3, f_hat = 0."""
    hx = law_params_size(nv) + N_P
    eso_read(X, field2(X, P, hx, X_Z, 3, nv), field(X, P, hx, X_STARTED, 1), nv)
    f_hat = out_block(X, F_HAT, nv)
    for j in range(nv):
        f_hat[j] = 0.0


@njit(cache=True, inline="always")
def eso_read(X, Z, started, nv):
    """The ESO's estimate into ``out``'s xi_hat = zhat3, the ESO started on the first
    tick after a reset at zhat = (z1, z1', 0) (``started``: 0 until then); adrc's and
    dobac_eso's."""
    if started[0] == 0.0:
        z1, z1_dot = out_block(X, Z1, nv), work_block(X, W_Z1_DOT, nv)
        for j in range(nv):
            Z[0, j] = z1[j]
            Z[1, j] = z1_dot[j]
            Z[2, j] = 0.0
        started[0] = 1.0
    xi_hat = out_block(X, XI_HAT, nv)
    for j in range(nv):
        xi_hat[j] = Z[2, j]


@njit(cache=True)
def eso_update(P, X, s_ddot):
    """The ESO over one period (explicit Euler), from y = z1 and the applied g u."""
    nv = s_ddot.shape[0]
    hp = law_params_size(nv)
    gain = field(P, P, hp, P_GAINS, 3)  # l1, l2, l3
    Z = field2(X, P, hp + N_P, X_Z, 3, nv)
    z1, gu = out_block(X, Z1, nv), work_block(X, W_GU, nv)
    eso_euler(gain, Z, z1, gu, gu, 0.0, s_ddot, period(P))


@njit(cache=True, inline="always")
def eso_euler(gain, Z, z1, gu, extra, weight, s_ddot, dt):
    """One explicit Euler step of the third-order ESO (l1, l2, l3 = ``gain``) of each
    joint from its measured z1 and its known input ``gu + weight * extra`` (adrc: g u
    alone, weight 0; dobac_eso: g u and the actor's f_hat, weight 1)."""
    for j in range(s_ddot.shape[0]):
        e = Z[0, j] - z1[j]
        known = gu[j] + weight * extra[j] if weight != 0.0 else gu[j]
        d1 = Z[1, j] - gain[0] * e
        d2 = Z[2, j] + (known - s_ddot[j]) - gain[1] * e
        d3 = -gain[2] * e
        Z[0, j] += dt * d1
        Z[1, j] += dt * d2
        Z[2, j] += dt * d3


@njit(cache=True)
def step(P, X, q, v, s, s_dot, s_ddot, M):
    """One tick of linear ADRC: the law with the ESO's zhat3, then the ESO's step."""
    begin(P, X, q, v, s, s_dot, s_ddot)
    estimate(P, X, v.shape[0])
    finish(P, X, M)
    eso_update(P, X, s_ddot)


class AdrcController(TrackingController):
    """Linear ADRC (``adrc``): the law with a per-joint ESO's estimate of f + d, the
    ESO's bandwidth w (``AdrcGains.bandwidth``) and its input gain b0 = M(q)^-1 of the
    nominal model."""

    name = "adrc"
    kernel = staticmethod(step)
    gains_class = AdrcGains

    def __init__(self, arm: Arm, law: LawConfig, gains: AdrcGains | None = None) -> None:
        gains = AdrcGains() if gains is None else gains
        params = Layout((("l", 3),))
        state = Layout((("z_hat", (3, arm.nv)), ("started", 1)))
        values = {"l": np.array(eso_gains(gains.bandwidth))}
        super().__init__(arm, law, gains, params, state, values)

    def reset(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Clear the ESO: its first tick starts it at (z1, z1', 0)."""
        super().reset(t, q, v)
        self.X[self._own_state_at :] = 0.0

    @property
    def z_hat(self) -> np.ndarray:
        """The ESO's state (zhat1 [rad], zhat2 [rad/s], zhat3 [rad/s^2]) by joint, (3, nv)."""
        return self.own_state("z_hat").copy()
