"""The law fed the true lumped term: the best the law can do (a baseline, not a controller
one could build).

With the command w = yr'' - k1 z1' - k2 z2, the true plant's acceleration equals w when
the torque is RNEA_true(q, v, w) + F(v) + tau_d(t) = M_true w + h_true(q, v) + F + tau_d,
so the lumped term the law must subtract is f + d = w - M^-1 (that torque), with M the
controller's nominal model. The oracle alone is handed the plant's truth, by definition:
any object with the true ``model`` (pin.Model) and ``external(t, v)`` (F(v) + tau_d(t)),
as :class:`dobac_pin.plant.Plant` has.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pinocchio as pin
from numba import njit

from ..exceptions import ConfigError, ModelError
from ..model.arm import Arm
from ..model.linalg import upper_matvec
from .base import TrackingController
from .config import LawConfig
from .gains import Gains
from .law import begin, finish, solve_nominal
from .layout import (
    F_HAT,
    W_DU,
    W_GU,
    XI_HAT,
    Layout,
    field2,
    law_params_size,
    out_block,
    work_block,
)


@dataclass(frozen=True)
class OracleGains(Gains):
    """The oracle has no gains of its own: it is handed the truth."""


class TrueDynamics(Protocol):
    """What the oracle reads of the plant: its true model and its unknown torques."""

    model: pin.Model

    def external(self, t: float, v: np.ndarray) -> np.ndarray: ...


@njit(cache=True)
def estimate(P, X, M):
    """xi_hat = w - M^-1 (M_true w + h_true + F + tau_d), f_hat = 0, from the terms the
    oracle's model_terms left in its state: M_true (upper triangle, nv rows), h_true,
    F + tau_d. The estimate is not learned, so it is all in xi_hat (the out layout's
    meaning: f_hat is the learned part); the law's g u = (w - 0) - xi_hat is the same
    number, bit for bit, as with the estimate in f_hat."""
    nv = M.shape[0]
    aux = field2(X, P, law_params_size(nv), 0, nv + 2, nv)
    w = work_block(X, W_GU, nv)
    tau = work_block(X, W_DU, nv)
    xi_hat = out_block(X, XI_HAT, nv)
    upper_matvec(aux[:nv], w, tau)
    for j in range(nv):
        tau[j] += aux[nv, j] + aux[nv + 1, j]
    solve_nominal(M, tau, X, xi_hat)  # NaN for a non-finite true torque: the run stops
    for j in range(nv):
        xi_hat[j] = w[j] - xi_hat[j]
    out_block(X, F_HAT, nv)[:] = 0.0


@njit(cache=True)
def step(P, X, q, v, s, s_dot, s_ddot, M):
    """One tick of the oracle: the law with the true lumped term as its estimate."""
    begin(P, X, q, v, s, s_dot, s_ddot)
    estimate(P, X, M)
    finish(P, X, M)


def check_truth(plant) -> None:
    """Refuse a plant whose Pinocchio ``model`` (what the oracle reads as the truth) is not
    the arm it integrates (``plant.model_is_truth``: a MuJoCo plant built from an MJCF file
    that is another arm, by ``plant.model_gap`` relative in M or the bias forces)."""
    if not getattr(plant, "model_is_truth", True):
        raise ConfigError(
            "controller",
            "oracle",
            "reads the truth from the plant's Pinocchio "
            "model, and this plant integrates another arm (its M(q) or bias "
            f"forces differ by {plant.model_gap:.3g} relative: an MJCF model that "
            "is not the URDF's): leave the oracle out",
        )


class OracleController(TrackingController):
    """The law with the true lumped term (computed from the plant's true model)."""

    name = "oracle"
    kernel = staticmethod(step)
    gains_class = OracleGains

    def __init__(
        self, arm: Arm, law: LawConfig, truth: TrueDynamics, gains: OracleGains | None = None
    ) -> None:
        if truth.model.nv != arm.nv:
            raise ModelError(f"the plant has nv = {truth.model.nv}, the arm nv = {arm.nv}")
        self.terms_rows = arm.nv + 2
        # its one state field: the terms of the true model, written each tick
        super().__init__(arm, law, gains, state=Layout((("terms", (arm.nv + 2, arm.nv)),)))
        self.truth = truth
        self._true_model = truth.model
        self._true_data = truth.model.createData()

    def check_plant(self, plant) -> None:
        if plant is not self.truth:
            raise ConfigError(
                "controller",
                self.name,
                "reads the truth of another plant than the one simulated: build it with this plant",
            )
        check_truth(plant)

    def model_terms(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """M_true(q) (upper triangle), h_true(q, v) = C v + G and F(v) + tau_d(t), of the
        plant's model as it is now (a new plant config rebuilds it)."""
        aux, nv = self.terms, self.nv
        if self.truth.model is not self._true_model:
            self._true_model = self.truth.model
            self._true_data = self._true_model.createData()
        model, data = self._true_model, self._true_data
        aux[:nv] = pin.crba(model, data, q)
        aux[nv] = pin.nonLinearEffects(model, data, q, v)
        aux[nv + 1] = self.truth.external(t, v)
        return aux
