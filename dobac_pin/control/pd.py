"""The feedback law alone: f_hat = xi_hat = 0 (no compensation of the unknown term)."""

from __future__ import annotations

from dataclasses import dataclass

from numba import njit

from .base import TrackingController
from .gains import Gains
from .law import begin, finish


@dataclass(frozen=True)
class PdGains(Gains):
    """The feedback law alone has no gains of its own (k1, k2 are the law's)."""


@njit(cache=True)
def step(P, X, q, v, s, s_dot, s_ddot, M):
    """u = M(q) (yr'' - k1 z1' - k2 z2), clipped at the nominal effort limits."""
    begin(P, X, q, v, s, s_dot, s_ddot)
    finish(P, X, M)


class PdController(TrackingController):
    """The filtered-error law with no estimate: a PD law in the filtered error z2."""

    name = "pd"
    kernel = staticmethod(step)
    gains_class = PdGains
