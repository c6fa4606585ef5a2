"""Classical RK4 over one control period under a held torque: the one implementation.

The stage algebra is compiled and works on a buffer B of 8 rows of nv:

    0 q (or, for a configuration space that is not R^n, the tangent increment from the
      step's start), 1 v, 2 q_i, 3 v_i, 4 sum w_i v_i, 5 sum w_i a_i, 6 tau, 7 tau_eff

Between stages the driver calls ABA at (q_i, v_i, tau_eff): ``tau_eff`` = tau - F(v_i) -
tau_d(t_i) is the torque ABA must see there. :class:`Rk4Stepper` drives one plant;
batched rollouts drive the same stages for many plants with ``pin.abaInParallel``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numba import njit

from ..model.limits import saturate
from .unknowns import E_LIMIT, external_torque

RK4_WEIGHTS = (1.0, 2.0, 2.0, 1.0)
RK4_NODES = (0.0, 0.5, 0.5, 1.0)  # c_i: stage i is evaluated at t + c_i h


@njit(cache=True, inline="always")
def rk4_finish(h, B, a):
    """RK4's last step (stage 4 of :func:`rk4_stage`): a = the fourth stage's
    acceleration; (q, v) in rows 0 and 1 of B advanced over h."""
    for j in range(B.shape[1]):
        B[5, j] += a[j]
        B[0, j] += (h / 6.0) * B[4, j]
        B[1, j] += (h / 6.0) * B[5, j]


@njit(cache=True)
def rk4_stage(i, h, t, B, a, E):
    """Prepare stage i of classical RK4 (see the module's buffer layout).

    ``a`` is the previous stage's acceleration (unused for i = 0). Writes the stage state
    (q_i, v_i) and the torque ABA must see there, tau - F(v_i) - tau_d(t_i); i = 4
    finishes the step into rows 0 and 1. Returns nothing: everything is in B.
    """
    w_prev = RK4_WEIGHTS
    nv = B.shape[1]
    if i == 4:
        rk4_finish(h, B, a)
        return
    if i > 0:
        for j in range(nv):
            B[5, j] += w_prev[i - 1] * a[j]
    c = RK4_NODES[i]
    for j in range(nv):
        if i == 0:
            B[2, j] = B[0, j]
            B[3, j] = B[1, j]
            B[4, j] = 0.0
            B[5, j] = 0.0
        else:
            B[2, j] = B[0, j] + c * h * B[3, j]  # q_i = q + c h v_{i-1}
            B[3, j] = B[1, j] + c * h * a[j]  # v_i = v + c h a_{i-1}
        B[4, j] += w_prev[i] * B[3, j]
    external_torque(t + c * h, B[3], E, B[7])
    for j in range(nv):
        B[7, j] = B[6, j] - B[7, j]


@njit(cache=True)
def rk4_begin(h, t, B, u, E):
    """Apply the torque (saturated at the actuators' limits, row E_LIMIT of E) into row 6
    and prepare stage 0 from the state in rows 0 and 1."""
    saturate(u, E[E_LIMIT], B[6])
    rk4_stage(0, h, t, B, B[1], E)


class Rk4Stepper:
    """Advances one plant over a control period ``dt`` under a held torque, in
    ``substeps`` RK4 steps, its state kept in its own buffer.

    ``q`` and ``v`` are the state (views, updated in place by :meth:`advance`), ``tau``
    the torque the actuators applied over the last period, :meth:`advance` returns the
    acceleration at its start (the ground truth a simulation logs).
    """

    def __init__(self, plant, dt: float) -> None:
        self.plant = plant
        self.model, self.data, self.E = plant.model, plant.model.createData(), plant.E
        self.substeps = plant.config.substeps
        self.h = dt / self.substeps
        nv = plant.nv
        self.B = np.zeros((8, nv))
        self.vector_space = plant.vector_space
        # On R^n the configuration lives in row 0; otherwise row 0 holds the tangent
        # increment of the step and the configuration is integrated with pin.integrate.
        self.q = self.B[0] if self.vector_space else np.zeros(plant.nq)
        self.v = self.B[1]
        self.tau = self.B[6]
        # The unknown torques F(v) + tau_d(t) at each stage: the compiled law of E, or the
        # plant's own external(t, v) when it has more (a Python tau_d(t), or a subclass
        # with its own friction law).
        compiled = plant.unknowns_compiled
        self.external = None if compiled else plant.external
        # Whether a simulation may drive the stages itself, in compiled code around
        # pin.aba (dobac_pin.sim's fused tick): one RK4 step on R^n, the unknowns in E.
        self.fused = type(self).advance is Rk4Stepper.advance and (
            self.vector_space and self.substeps == 1 and compiled
        )

    def load(self, q: np.ndarray, v: np.ndarray) -> None:
        self.q[:] = q
        self.v[:] = v

    def advance(self, t: float, u: np.ndarray) -> np.ndarray:
        """Hold u (saturated) over [t, t + dt]; returns the acceleration at t."""
        B, E, h = self.B, self.E, self.h
        model, data, aba = self.model, self.data, pin.aba
        a0 = None
        for k in range(self.substeps):
            tk = t + k * h
            if not self.vector_space:
                q0 = self.q.copy()
                B[0] = 0.0
            if k == 0:
                rk4_begin(h, tk, B, u, E)
            else:
                rk4_stage(0, h, tk, B, B[1], E)
            for i in range(1, 5):
                q_i = B[2] if self.vector_space else pin.integrate(model, q0, B[2])
                if self.external is not None:
                    B[7] = B[6] - self.external(tk + RK4_NODES[i - 1] * h, B[3])
                a = aba(model, data, q_i, B[3], B[7])
                if a0 is None:
                    a0 = a
                rk4_stage(i, h, tk, B, a, E)
            if not self.vector_space:
                self.q[:] = pin.integrate(model, q0, B[0])
        return a0


class EulerStepper(Rk4Stepper):
    """Explicit Euler over ``substeps`` steps per period (for comparison; RK4 is the default)."""

    def advance(self, t: float, u: np.ndarray) -> np.ndarray:
        plant, h = self.plant, self.h
        saturate(u, self.E[E_LIMIT], self.tau)
        a0 = None
        q, v = self.q.copy(), self.v.copy()
        for k in range(self.substeps):
            a = plant.acceleration(t + k * h, q, v, self.tau)
            a0 = a if a0 is None else a0
            q, v = pin.integrate(self.model, q, v * h), v + a * h
        self.q[:] = q
        self.v[:] = v
        return a0
