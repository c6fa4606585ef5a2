"""What the loop computes each tick besides the controller and the plant, compiled: the
log row, the ground truth of the lumped term, and the divergence check."""

from __future__ import annotations

import numpy as np
from numba import njit

from ..control.registry import controller_step
from ..exceptions import ModelError
from ..model.linalg import NOT_POSITIVE_DEFINITE, SOLVED, spd_solve
from ..plant.rk4 import rk4_begin, rk4_finish


@njit(cache=True)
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


@njit(cache=True)
def diverged(q, v, max_velocity):
    """Index of a joint whose velocity is beyond max_velocity or NaN (0 for a non-finite
    q), or -1."""
    for j in range(v.shape[0]):
        if not (abs(v[j]) <= max_velocity):  # also catches NaN
            return j
    for j in range(q.shape[0]):
        if not np.isfinite(q[j]):
            return 0
    return -1


@njit(cache=True)
def record_state(row, q, v, out):
    """The first columns of a log row (see result.log_layout): q, v; and out after tau."""
    nq, nv = q.shape[0], v.shape[0]
    for j in range(nq):
        row[j] = q[j]
    for j in range(nv):
        row[nq + j] = v[j]
    o = nq + 2 * nv
    for j in range(out.shape[0]):
        row[o + j] = out[j]


@njit(cache=True)
def record_outcome(row, tau, a0, M, W, q_next, v_next, max_velocity, record):
    """The rest of the row when ``record`` (the applied torque and the true f + d at the
    tick's start), and the divergence check of the new state (a joint index, or -1)."""
    nv = tau.shape[0]
    if record:
        o = q_next.shape[0] + nv  # after q and v
        for j in range(nv):
            row[o + j] = tau[j]
        lumped_truth(a0, M, tau, W, row[row.shape[0] - nv :])
    return diverged(q_next, v_next, max_velocity)


# The fused tick on a plant integrated stage by stage (Rk4Stepper.fused): the
# controller's kernel and the plant's first RK4 stage in one call, Pinocchio's four
# ABA calls in between, and the last stage with the log and the divergence check in one.


@njit(cache=True)
def tick_start(code, P, X, s, s_dot, s_ddot, M, aux, t, h, B, E):
    """The controller's step on the state in rows 0 and 1 of B, then its torque (the
    first nv entries of its out, at the start of X) applied and RK4 stage 0 prepared."""
    controller_step(code, P, X, B[0], B[1], s, s_dot, s_ddot, M, aux, t)
    rk4_begin(h, t, B, X[: B.shape[1]], E)


@njit(cache=True)
def tick_end(k, h, B, a, a1, M, LOG, out, W, max_velocity, every):
    """RK4's last stage into rows 0 and 1 of B; row k // every of the log (when k is a
    recorded tick: the applied torque, out and the true f + d at the tick's start) and
    the new state into the next recorded row; the divergence check (a joint, or -1)."""
    rk4_finish(h, B, a)
    nv = B.shape[1]
    if k % every == 0:
        row = LOG[k // every]
        o = 2 * nv
        for j in range(nv):
            row[o + j] = B[6, j]
        o += nv
        for j in range(out.shape[0]):
            row[o + j] = out[j]
        lumped_truth(a1, M, B[6], W, row[row.shape[0] - nv :])
    if (k + 1) % every == 0 and (k + 1) // every < LOG.shape[0]:
        row = LOG[(k + 1) // every]
        for j in range(nv):
            row[j] = B[0, j]
            row[nv + j] = B[1, j]
    return diverged(B[0], B[1], max_velocity)
