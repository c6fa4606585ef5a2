"""MuJoCo's integrator over one control period, for one MuJoCo plant and run."""

from __future__ import annotations

import copy

import mujoco
import numpy as np

from .mujoco_callback import MAX_CTRL, ctrl_torque, install_control, register
from .pinocchio_plant import Plant
from .unknowns import E_LIMIT

__all__ = ["MAX_CTRL", "MujocoStepper"]


class MujocoStepper:
    """Advances one MuJoCo plant over a control period ``dt`` under a held torque.

    ``q``, ``v`` (Pinocchio's coordinates) and ``tau`` (the torque MuJoCo's actuators
    applied over the last period, after their force range) are updated in place by
    :meth:`advance`, which returns MuJoCo's acceleration at the tick start (``qacc`` of
    its ``mj_forward`` there: the ground truth the loop logs). The loop's fused tick never
    applies (``fused`` is False): it drives Pinocchio's RK4 stages.
    """

    fused = False

    def __init__(self, plant: Plant, dt: float) -> None:  # a MujocoPlant
        self.plant = plant
        self.substeps = plant.config.substeps
        self.h = dt / self.substeps
        self.m = copy.copy(plant.mj_model)
        self.m.opt.timestep = self.h
        self.d = mujoco.MjData(self.m)
        self.layout = plant.layout
        self.model, self.E = plant.model, plant.E
        self.vector_space = plant.vector_space
        self.q = np.zeros(plant.nq)
        self.v = np.zeros(plant.nv)
        self.tau = np.zeros(plant.nv)
        self._limit = plant.E[E_LIMIT]
        self._u = np.zeros(plant.nv)
        integrator = plant.integrator
        self._integrate = (
            (lambda m, d: mujoco.mj_RungeKutta(m, d, 4))
            if integrator == "RK4"
            else mujoco.mj_Euler
            if integrator == "Euler"
            else mujoco.mj_implicit
        )
        self._handler = plant.unknowns_handler()
        register(self, self.d, self._handler)

    def load(self, q: np.ndarray, v: np.ndarray) -> None:
        self.q[:] = q
        self.v[:] = v
        self.layout.to_mujoco(self.q, self.v, self.d)

    def advance(self, t: float, u: np.ndarray) -> np.ndarray:
        """Hold u over [t, t + dt] (saturated at the effort limits, as MuJoCo's actuators
        would); returns the acceleration at t. A NaN u, or one beyond MuJoCo's
        :data:`MAX_CTRL` on an unlimited joint, makes the state NaN (the loop sees a
        divergence, as on the Pinocchio plant), where MuJoCo would zero every control and go
        on. MuJoCo's warnings while stepping go to the plant's ``mujoco_notes``."""
        m, d, layout = self.m, self.d, self.layout
        if self._handler is not None:
            install_control()  # (unless another library replaced it since)
        if not ctrl_torque(u, self._limit, self._u):
            self.q[:] = np.nan
            self.v[:] = np.nan
            self.tau[:] = self._u
            return np.full(self.v.shape, np.nan)
        d.time = float(t)
        d.ctrl[layout.ctrl] = self._u
        a0 = None
        warning = mujoco.get_mju_user_warning()  # (noted, inline: this runs every tick)
        mujoco.set_mju_user_warning(self.plant.mujoco_notes.append)
        try:
            for _ in range(self.substeps):
                mujoco.mj_forward(m, d)
                if a0 is None:
                    a0 = layout.velocity(d.qacc)
                    self.tau[:] = layout.velocity(d.qfrc_actuator)
                self._integrate(m, d)
        finally:
            mujoco.set_mju_user_warning(warning)
        layout.from_mujoco(d, self.q, self.v)
        return a0
