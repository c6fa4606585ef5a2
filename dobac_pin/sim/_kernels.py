"""What the loop computes each tick besides the controller and the plant, compiled: the
log row, the ground truth of the lumped term, the divergence check, and the fused tick's
two calls (and the start of a tick through the sensor model).

The calls that run the controller's kernel are compiled once per kernel
(:func:`dobac_pin._jit.specialise`): :data:`TICK_STARTS` and :data:`SENSED_TICK_STARTS`,
indexed by the kernel's code (:func:`dobac_pin.control.registry.kernel_code`), so that a
run compiles only its own controller.

Each compiled copy holds its kernel compiled into it, and numba's on-disk cache checks
only the file a function is written in; the package therefore caches in one folder per
version of its compiled code (:mod:`dobac_pin._numba_cache`), so that an edit of a
kernel, or of what it calls, compiles the tick starts afresh too."""

from __future__ import annotations

import numpy as np
from numba import njit

from .._jit import kernel_name, specialise
from ..control.law import period
from ..control.registry import KERNELS
from ..exceptions import ModelError
from ..model.linalg import NOT_POSITIVE_DEFINITE, SOLVED, spd_solve
from ..plant.rk4 import rk4_begin, rk4_finish
from ..plant.sensors import X_Q, X_V, actuate


@njit(cache=True, inline="always")
def lumped_truth(a, M, tau, W, out):
    """out = a - M^-1 tau, f + d as the controller's nominal model defines it (M from
    its upper triangle; W is (nv + 1, nv) scratch); NaN when tau is not finite."""
    nv = a.shape[0]
    x = W[nv]
    status = spd_solve(M, tau, W[:nv], x)
    if status == NOT_POSITIVE_DEFINITE:
        raise ModelError("the nominal mass matrix is not positive definite")
    if status == SOLVED:
        for j in range(nv):
            out[j] = a[j] - x[j]
    else:  # a non-finite torque: the run stops, its last row says so
        out[:] = np.nan


@njit(cache=True, inline="always")
def diverged(q, v, max_velocity):
    """-1, or what left the admissible region: j < nv for the velocity of coordinate j
    (beyond max_velocity, or NaN), nv + i for entry i of q (not finite)."""
    nv = v.shape[0]
    for j in range(nv):
        if not (abs(v[j]) <= max_velocity):  # also catches NaN
            return j
    for i in range(q.shape[0]):
        if not np.isfinite(q[i]):
            return nv + i
    return -1


@njit(cache=True, inline="always")
def log_row(row, q, v, tau, out, a0, M, W):
    """One row of a run's log (see result.log_layout): q and v at the tick, the torque
    applied over it, the controller's out, and the true f + d = a0 - M^-1 tau at the tick
    (a0 the true acceleration there). The one writer of every kind of tick."""
    nq, nv = q.shape[0], v.shape[0]
    for i in range(nq):
        row[i] = q[i]
    o = nq
    for j in range(nv):
        row[o + j] = v[j]
        row[o + nv + j] = tau[j]
    o += 2 * nv
    for j in range(out.shape[0]):
        row[o + j] = out[j]
    lumped_truth(a0, M, tau, W, row[o + out.shape[0] :])


@njit(cache=True)
def log_tick(row, q0, v0, tau, out, a0, M, W, q, v, max_velocity, record):
    """The stepper tick's end: the row of the tick (from its start state q0, v0) when
    ``record``, and the divergence check of the new state (q, v)."""
    if record:
        log_row(row, q0, v0, tau, out, a0, M, W)
    return diverged(q, v, max_velocity)


# The fused tick on a plant integrated stage by stage (Rk4Stepper.fused): the
# controller's kernel and the plant's first RK4 stage in one call, Pinocchio's four
# ABA calls in between, and the last stage with the log and the divergence check in one.


def _tick_start(k, t, P, X, REF, M, B, E):
    """The controller's step at tick k (the reference's s, s', s'' in REF[k]) on the
    state in rows 0 and 1 of B, then its torque (the first nv entries of its out, at the
    start of X) applied and RK4 stage 0 prepared, over one control period."""
    ref = REF[k]
    kernel(P, X, B[0], B[1], ref[0], ref[1], ref[2], M)  # noqa: F821 (bound by specialise)
    rk4_begin(period(P), t, B, X[: B.shape[1]], E)


def _sensed_tick_start(k, t, P, X, REF, M, B, E, SP, SX):
    """:func:`tick_start` through the sensor model (its parameters SP and state SX,
    :mod:`dobac_pin.plant.sensors`): the controller's step on what the sensors measured
    (left in SX by :func:`~dobac_pin.plant.sensors.sense`), then the drives' lagged
    torque applied and RK4 stage 0 prepared from the true state in rows 0 and 1 of B."""
    ref = REF[k]
    kernel(P, X, SX[X_Q], SX[X_V], ref[0], ref[1], ref[2], M)  # noqa: F821 (bound by specialise)
    tau = actuate(SP, SX, k, X[: B.shape[1]])
    rk4_begin(period(P), t, B, tau, E)


# One compiled copy of each per kernel code, compiled on its first call.
# Inlined where compiled code calls them (the compiled loop's C functions,
# dobac_pin.sim.native): otherwise each is compiled on its own first and then again into
# the C function that calls it, seconds of a first run for a few lines. (What may raise,
# the kernel, stays a call in them: numba's try/except does not catch a raise inlined.)
TICK_STARTS = tuple(specialise(_tick_start, k, kernel_name(k), inline="always") for k in KERNELS)
SENSED_TICK_STARTS = tuple(
    specialise(_sensed_tick_start, k, kernel_name(k), inline="always") for k in KERNELS
)


@njit(cache=True)  # a call: numba's try/except does not catch what inlined code raises
def tick_end(k, h, B, a, a1, M, LOG, out, W, max_velocity, every):
    """Row k // every of the log when k is a recorded tick (rows 0 and 1 of B still hold
    the tick's start state), RK4's last stage into them, and the divergence check."""
    if k % every == 0:
        log_row(LOG[k // every], B[0], B[1], B[6], out, a1, M, W)
    rk4_finish(h, B, a)
    return diverged(B[0], B[1], max_velocity)
