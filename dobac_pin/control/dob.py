"""The disturbance observer alone: Controller 1 of Liang et al. (2023) with its actor and
critic switched off, so that what the learning adds on top of the observer shows.

    xi_hat = h + a v,   f_hat = 0                    the observer, Eq. (7), a = observer_bandwidth
    g u    = w - xi_hat                              the law, Eq. (8)
    h'     = -a (h + a v) - a g u                    Eq. (7) with f_hat = 0

from the compiled equations of :mod:`.observer`. Its numbers are Controller 1's with the
actor frozen at zero (ka1 = ka2 = ka3 = 0, zero initial weights), to the last bit: with
Wa = 0 the actor's output is exactly 0 and the critic only ever reaches the torque
through the actor. With no critic, estimator or RBF layer to run, its tick is cheaper.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from ..model.arm import Arm
from ._buffers import rebind
from .base import TrackingController
from .config import EULER_BOUND, LawConfig
from .gains import Gains, gain
from .law import begin, finish, period
from .layout import F_HAT, W_GU, XI_HAT, Layout, field, law_params_size, out_block, work_block
from .observer import DisturbanceObserver, observer_estimate, observer_update


@dataclass(frozen=True)
class DobGains(Gains):
    """The observer's one gain."""

    observer_bandwidth: float = gain(
        80.0,
        unit="1/s",
        meaning="disturbance-observer gain a, Eq. (7): the bandwidth of its estimate of f + d",
        rule="2 (k1 + k2) (80 /s at the default law; 73-80 /s measured best under "
        "realistic sensing)",
        check="positive",
        search=(10.0, 400.0),
        log=True,
        stable=(0.0, 4000.0),
        stable_note=EULER_BOUND,
    )

    @classmethod
    def for_arm(cls, arm, law: LawConfig) -> DobGains:
        """a = 2 (k1 + k2): an observer twice as fast as the law it feeds."""
        return cls(observer_bandwidth=2.0 * law.bandwidth)


P_A, N_P = range(2)  # own parameters: the observer gain a [1/s]
X_H = 0  # own state: the observer's h


@njit(cache=True)
def step(P, X, q, v, s, s_dot, s_ddot, M):
    """One tick: the law with the observer's estimate, then the observer's Euler step."""
    nv = v.shape[0]
    hp = law_params_size(nv)
    a = field(P, P, hp, P_A, 1)[0]
    h = field(X, P, hp + N_P, X_H, nv)
    f_hat, xi_hat = out_block(X, F_HAT, nv), out_block(X, XI_HAT, nv)
    begin(P, X, q, v, s, s_dot, s_ddot)
    f_hat[:] = 0.0
    observer_estimate(h, v, a, xi_hat)
    finish(P, X, M)
    observer_update(h, v, f_hat, work_block(X, W_GU, nv), a, period(P))  # Eq. (7)


class DobController(TrackingController):
    """The disturbance observer of Controller 1 without the actor-critic (``dob``)."""

    name = "dob"
    kernel = staticmethod(step)
    gains_class = DobGains

    def __init__(self, arm: Arm, law: LawConfig, gains: DobGains | None = None) -> None:
        gains = DobGains() if gains is None else gains
        params, state = Layout((("a", 1),)), Layout((("h", arm.nv),))
        super().__init__(arm, law, gains, params, state, {"a": gains.observer_bandwidth})

    def _bind(self) -> None:
        """The observer holds a view of the state buffer (see DobacController._bind)."""
        super()._bind()
        if "observer" not in self.__dict__:
            self.observer = DisturbanceObserver(
                self.gains.observer_bandwidth, self.nv, buffer=self.own_state("h")
            )
        else:
            rebind(self.observer, "h", self.own_state("h"))

    def reset(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Start with xi_hat = 0 (h = -a v0), as Controller 1 does."""
        super().reset(t, q, v)
        self.observer.reset(v)
