"""The filtered-error tracking law, Eqs. (3) and (8) of Liang et al. (2023), compiled once.

    z1 = q - yr,   z2 = z1' + k1 z1,
    w  = yr'' - k1 z1' - k2 z2                     the acceleration the law asks for
    g u = w - f_hat - xi_hat,   u = M(q) (g u)

Every controller runs this law; what it supplies is its estimate of the lumped unknown
term f + d, in two parts (``f_hat`` learned, ``xi_hat`` observed). A controller's
compiled step is

    begin(P, X, q, v, s, s_dot, s_ddot)            z1, z1', w
    ... its estimate: f_hat, xi_hat into out ...
    finish(P, X, M)                                g u, u, saturation, anti-windup
    ... its learning: the states it advances, from the applied g u ...

The controller clips its torque at its nominal model's effort limits (when asked) and
then corrects g u to what is applied, so that its observers and estimators see the
torque the actuators deliver (anti-windup).

:func:`begin`, :func:`finish` and :func:`solve_nominal` are inlined into each
controller's step (numba ``inline="always"``): a call of a compiled function takes and
drops a reference to each array it is given, ~0.1 us of a microsecond step for begin's
seven.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..exceptions import ModelError
from ..model.limits import saturate
from ..model.linalg import NOT_POSITIVE_DEFINITE, SOLVED, spd_solve, upper_matvec
from .layout import (
    F_HAT,
    LAW_DT,
    LAW_K1,
    LAW_K2,
    LAW_LIMIT,
    LAW_LIMITED,
    LAW_QHOME,
    U_DEMAND,
    W_DGU,
    W_DU,
    W_GU,
    W_Z1_DOT,
    XI_HAT,
    Z1,
    U,
    cholesky_work,
    law_row,
    out_block,
    work_block,
)


@njit(cache=True, inline="always")
def begin(P, X, q, v, s, s_dot, s_ddot):
    """Eq. (3) and the command before compensation: z1 = (q - q_home) - s, z1' = v - s'
    into out and the scratch, w = s'' - k1 z1' - k2 (z1' + k1 z1) into the g u block.

    q - q_home must be the joint coordinates (an arm whose configuration space is R^n);
    for other arms the caller passes coordinates and a shifted s (see
    TrackingController.compute)."""
    nv = v.shape[0]
    q_home = law_row(P, LAW_QHOME, nv)
    z1 = out_block(X, Z1, nv)
    z1_dot = work_block(X, W_Z1_DOT, nv)
    w = work_block(X, W_GU, nv)
    k1, k2 = P[LAW_K1], P[LAW_K2]
    for j in range(nv):
        z1[j] = (q[j] - q_home[j]) - s[j]
        z1_dot[j] = v[j] - s_dot[j]
        w[j] = s_ddot[j] - k1 * z1_dot[j] - k2 * (z1_dot[j] + k1 * z1[j])


@njit(cache=True, inline="always")
def feedforward_block(X, nv):
    """The feed-forward torque [N m] :func:`finish` adds to the command: the nv entries
    before the last of X (the last says whether it is on: 0.0 off, the law's arithmetic
    then untouched). See TrackingController.set_feedforward."""
    o = X.shape[0] - nv - 1
    return X[o : o + nv]


@njit(cache=True, inline="always")
def finish(P, X, M):
    """Eq. (8) from the estimate in out: g u = w - f_hat - xi_hat, u = M g u (+ the
    feed-forward torque when it is on), clipped at the nominal effort limits with g u
    corrected to what is applied.

    The feed-forward torque is not part of g u: an observer that reads g u takes its
    effect for a disturbance (and cancels it over its bandwidth).

    M is the nominal mass matrix, of which only the upper triangle is read (pin.crba)."""
    nv = M.shape[0]
    u = out_block(X, U, nv)
    u_demand = out_block(X, U_DEMAND, nv)
    f_hat = out_block(X, F_HAT, nv)
    xi_hat = out_block(X, XI_HAT, nv)
    gu = work_block(X, W_GU, nv)
    for j in range(nv):
        gu[j] = gu[j] - f_hat[j] - xi_hat[j]
    upper_matvec(M, gu, u_demand)
    if X[X.shape[0] - 1] != 0.0:  # the hook's feed-forward torque, added before the clip
        tau_ff = feedforward_block(X, nv)
        for j in range(nv):
            u_demand[j] += tau_ff[j]
    for j in range(nv):
        u[j] = u_demand[j]
    if P[LAW_LIMITED] > 0.0 and saturate(u, law_row(P, LAW_LIMIT, nv), u):
        # anti-windup: g u of the applied torque, g (u - u_demand) added
        du = work_block(X, W_DU, nv)
        dgu = work_block(X, W_DGU, nv)
        for j in range(nv):
            du[j] = u[j] - u_demand[j]
        status = spd_solve(M, du, cholesky_work(X, nv), dgu)
        if status == NOT_POSITIVE_DEFINITE:
            raise ModelError("the nominal mass matrix is not positive definite")
        if status == SOLVED:  # (not for a non-finite demand: the run is diverging)
            for j in range(nv):
                gu[j] += dgu[j]


@njit(cache=True, inline="always")
def solve_nominal(M, b, X, x):
    """x = M^-1 b for the nominal mass matrix M (upper triangle), by Cholesky in the law's
    work matrix: what a controller's estimate uses to bring a torque [N m] into the law's
    acceleration units [rad/s^2]. A singular M (a degenerate model) raises ModelError; a
    non-finite b or M (a diverging run) leaves x NaN, which the loop then stops on."""
    status = spd_solve(M, b, cholesky_work(X, M.shape[0]), x)
    if status == NOT_POSITIVE_DEFINITE:
        raise ModelError("the nominal mass matrix is not positive definite")
    if status != SOLVED:
        x[:] = np.nan


@njit(cache=True, inline="always")
def period(P):
    """The control period dt [s]."""
    return P[LAW_DT]
