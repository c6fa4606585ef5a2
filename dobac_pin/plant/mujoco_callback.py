"""MuJoCo's process-wide hooks, shared by every MuJoCo plant: the control callback that
applies the unknown torques at every evaluation of the dynamics (one per process,
routed by MjData), MuJoCo's warnings kept as notes, and the torque MuJoCo is handed.

MuJoCo has one control callback per process (mjcb_control); it is called by every
mj_forward, and by each stage of mj_RungeKutta, with the stage's qvel and time. The
callback looks up the MjData it is called for; MjData this module did not register go to
the callback that was installed before (if any). It is installed while a plant or stepper
that needs it lives, and removed during a compile (MuJoCo's compiler runs the dynamics on
an MjData of its own, which a Python callback cannot be handed). Each entry holds its
MjData, so that no other MjData can take its id while it is there.
"""

from __future__ import annotations

import contextlib
import weakref
from collections.abc import Callable

import mujoco
import numpy as np

from ..model.limits import saturate
from .unknowns import E_VISCOUS, external_torque

# MuJoCo's sanity limit (mjMAXVAL, 1e10): a control of larger magnitude (or NaN) makes
# mj_forward warn "Nan, Inf or huge value in CTRL" and zero every control. The plant hands
# MuJoCo none: a limited joint's torque is saturated first (as the Pinocchio plant does,
# and as MuJoCo's force range would have), anything still beyond makes the state NaN.
MAX_CTRL = float(mujoco.mjMAXVAL)

HANDLERS: dict[int, tuple[mujoco.MjData, Callable[[mujoco.MjData], None]]] = {}
_previous_control: list = [None]


def _control(m: mujoco.MjModel, d: mujoco.MjData) -> None:
    entry = HANDLERS.get(id(d))
    if entry is not None and entry[0] is d:
        entry[1](d)
    elif _previous_control[0] is not None:
        _previous_control[0](m, d)


def install_control() -> None:
    """Make :func:`_control` MuJoCo's control callback (keeping one set by someone else)."""
    current = mujoco.get_mjcb_control()
    if current is not _control:
        _previous_control[0] = current
        mujoco.set_mjcb_control(_control)


class UnknownsCallback:
    """qfrc_applied = -(coulomb tanh(v / smoothing) + tau_d(t)) in MuJoCo's dof order: the
    Pinocchio plant's law (:func:`~dobac_pin.plant.unknowns.external_torque`) without its
    viscous term, which is MuJoCo's joint damping."""

    def __init__(self, E: np.ndarray, dofs: np.ndarray, fn) -> None:
        order = np.argsort(dofs)  # MuJoCo dof i is Pinocchio velocity order[i]
        self.E = np.ascontiguousarray(E[:, order])
        self.E[E_VISCOUS] = 0.0
        self.dofs = dofs
        self.fn = fn
        self.out = np.empty(E.shape[1])

    def __call__(self, d: mujoco.MjData) -> None:
        out = self.out
        external_torque(d.time, d.qvel, self.E, out)
        if self.fn is not None:
            extra = np.empty_like(out)
            extra[self.dofs] = np.asarray(self.fn(d.time), dtype=float)
            out += extra
        np.negative(out, out=d.qfrc_applied)


def register(owner, data: mujoco.MjData, handler: UnknownsCallback | None) -> None:
    """Route the control callback for ``data`` to ``handler`` while ``owner`` lives."""
    if handler is None:
        return
    install_control()
    key = id(data)
    HANDLERS[key] = (data, handler)
    weakref.finalize(owner, unregister, data)


def unregister(data: mujoco.MjData) -> None:
    """Forget an MjData's handler; the last one gone, give the callback back."""
    entry = HANDLERS.get(id(data))
    if entry is not None and entry[0] is data:
        del HANDLERS[id(data)]
    if not HANDLERS and mujoco.get_mjcb_control() is _control:
        mujoco.set_mjcb_control(_previous_control[0])


@contextlib.contextmanager
def noted(notes: list[str]):
    """MuJoCo's warnings into ``notes`` for the duration (its default handler prints them
    and appends them to MUJOCO_LOG.TXT in the working folder)."""
    warning = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(notes.append)
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(warning)


def ctrl_torque(u: np.ndarray, limit: np.ndarray, out: np.ndarray) -> bool:
    """out = the torque MuJoCo's actuators are given for u (Pinocchio's velocity order):
    u saturated at ``limit`` (inf where none); whether MuJoCo takes it (every entry within
    :data:`MAX_CTRL`, none NaN). Saturating first changes nothing MuJoCo would have applied
    (its force range clips at the same limit) but keeps a huge finite torque on a limited
    joint from being zeroed, as the Pinocchio plant clips it."""
    saturate(u, limit, out)
    return bool(np.all(np.abs(out) <= MAX_CTRL))


@contextlib.contextmanager
def compiling(notes: list[str]):
    """No control callback for the duration (a compile), and MuJoCo's warnings into
    ``notes`` (its default handler prints them and appends them to MUJOCO_LOG.TXT in the
    working folder)."""
    control = mujoco.get_mjcb_control()
    mujoco.set_mjcb_control(None)
    try:
        with noted(notes):
            yield
    finally:
        mujoco.set_mjcb_control(control)
