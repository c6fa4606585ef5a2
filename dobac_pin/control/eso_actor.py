"""The compiled equations of ``dobac_eso`` (:mod:`.dobac_eso`): DOBAC's actor on ADRC's
extended state observer, with its guard and its robust update.

    f_hat  = g(xa) Wa^T phi_a(xa)                  the actor, faded by its guard g
    xi_hat = zhat3                                 the ESO's residual, ~ f + d - f_hat
    Wa    <- (1 - ka2 dt) Wa + dt g ka3 phi_a dz(xi_hat)^T / (1 + |phi_a|^2)
    Wa    <- Wa min(1, W_max / |Wa|_F)             projection onto a ball
    the ESO (Gao's, poles at -w) on y = z1 with the input g u + f_hat - s''

:func:`guard_fade` is the guard; :func:`estimate`, :func:`learn` and :func:`step` the
kernel, on the flat arrays of :func:`eso_actor_layouts` (docs/architecture.md, "How a
controller is built").
"""

from __future__ import annotations

import math

from numba import njit

from .adrc import eso_euler, eso_read
from .law import begin, finish, period
from .layout import (
    F_HAT,
    LAW_QHOME,
    W_GU,
    WA_NORM,
    XI_HAT,
    Z1,
    Layout,
    field,
    field2,
    law_params_size,
    law_row,
    out_block,
    out_scalar,
    work_block,
)
from .rbf import rbf_features

# The gains vector, the first own parameter field.
G_KA2, G_KA3, G_INV_B2, G_NA, G_BOUND, G_DEAD, G_MARGIN, G_WIDTH, G_INPUT = range(9)
N_GAINS = 9
P_GAINS, P_L, P_CA, P_OA, P_SA, P_LO, P_HI, N_P = range(8)
X_WA, X_Z, X_STARTED, X_XA, X_PHI, X_FADE = range(6)


def eso_actor_layouts(n_a: int, nv: int) -> tuple[Layout, Layout]:
    """The own parameters and state (in the order of the P_* and X_* indices)."""
    params = Layout(
        (
            ("gains", N_GAINS),
            ("l", 3),
            ("actor_centers", (n_a, 2 * nv)),
            ("actor_offset", 2 * nv),
            ("actor_scale", 2 * nv),
            ("span_lo", 2 * nv),  # the centres' span, per normalised coordinate
            ("span_hi", 2 * nv),
        )
    )
    state = Layout(
        (
            ("Wa", (n_a, nv)),
            ("z_hat", (3, nv)),
            ("started", 1),
            ("xa", 2 * nv),
            ("phi_a", n_a),
            ("fade", 1),
        )
    )
    return params, state


@njit(cache=True)
def guard_fade(xa, offset, scale, lo, hi, margin, width):
    """The guard's fade: 1 while the normalised input lies within ``margin`` of the
    centres' span [lo, hi] in every coordinate, 0 beyond ``margin + width``, a raised
    cosine between."""
    excess = 0.0
    for k in range(xa.shape[0]):
        x = (xa[k] - offset[k]) / scale[k]
        d = max(lo[k] - x, x - hi[k])
        if d > excess:
            excess = d
    if excess <= margin:
        return 1.0
    if excess >= margin + width:
        return 0.0
    return 0.5 * (1.0 + math.cos(math.pi * (excess - margin) / width))


@njit(cache=True)
def estimate(P, X, q, v, s, s_dot):
    """f_hat = g Wa^T phi_a(xa), g the guard's fade at xa, and xi_hat = zhat3 (the ESO
    started at (z1, z1', 0) on the first tick after reset)."""
    nv = v.shape[0]
    hp = law_params_size(nv)
    hx = hp + N_P
    g = field(P, P, hp, P_GAINS, N_GAINS)
    n_a = int(g[G_NA])
    xa = field(X, P, hx, X_XA, 2 * nv)
    if g[G_INPUT] > 0.0:
        for j in range(nv):
            xa[j] = s[j]
            xa[nv + j] = s_dot[j]
    else:
        q_home = law_row(P, LAW_QHOME, nv)
        for j in range(nv):
            xa[j] = q[j] - q_home[j]
            xa[nv + j] = v[j]
    offset, scale = field(P, P, hp, P_OA, 2 * nv), field(P, P, hp, P_SA, 2 * nv)
    fade = guard_fade(
        xa,
        offset,
        scale,
        field(P, P, hp, P_LO, 2 * nv),
        field(P, P, hp, P_HI, 2 * nv),
        g[G_MARGIN],
        g[G_WIDTH],
    )
    field(X, P, hx, X_FADE, 1)[0] = fade
    phi = field(X, P, hx, X_PHI, n_a)
    rbf_features(xa, offset, scale, field2(P, P, hp, P_CA, n_a, 2 * nv), g[G_INV_B2], phi)
    Wa = field2(X, P, hx, X_WA, n_a, nv)
    f_hat = out_block(X, F_HAT, nv)
    for j in range(nv):
        acc = 0.0
        for i in range(n_a):
            acc += Wa[i, j] * phi[i]
        f_hat[j] = fade * acc
    eso_read(X, field2(X, P, hx, X_Z, 3, nv), field(X, P, hx, X_STARTED, 1), nv)


@njit(cache=True)
def learn(P, X, s_ddot):
    """The actor's robust update from this tick's residual xi_hat, then the ESO over one
    period (explicit Euler) from y = z1 and the applied g u + f_hat."""
    nv = s_ddot.shape[0]
    hp = law_params_size(nv)
    hx = hp + N_P
    g = field(P, P, hp, P_GAINS, N_GAINS)
    n_a = int(g[G_NA])
    dt = period(P)
    Wa = field2(X, P, hx, X_WA, n_a, nv)
    phi = field(X, P, hx, X_PHI, n_a)
    fade = field(X, P, hx, X_FADE, 1)[0]
    f_hat, xi_hat = out_block(X, F_HAT, nv), out_block(X, XI_HAT, nv)
    phi2 = 0.0
    for i in range(n_a):
        phi2 += phi[i] * phi[i]
    rate = dt * fade * g[G_KA3] / (1.0 + phi2)
    keep = 1.0 - dt * g[G_KA2]
    dead = g[G_DEAD]
    norm2 = 0.0
    for j in range(nv):
        e = xi_hat[j]  # dz(e): the residual beyond the dead-zone
        e = e - dead if e > dead else (e + dead if e < -dead else 0.0)
        for i in range(n_a):
            w = keep * Wa[i, j] + rate * phi[i] * e
            Wa[i, j] = w
            norm2 += w * w
    norm = math.sqrt(norm2)
    if norm > g[G_BOUND]:  # the projection onto the ball |Wa|_F <= W_max
        shrink = g[G_BOUND] / norm
        for j in range(nv):
            for i in range(n_a):
                Wa[i, j] *= shrink
        norm = g[G_BOUND]
    X[out_scalar(nv, WA_NORM)] = norm
    gain3 = field(P, P, hp, P_L, 3)
    Z = field2(X, P, hx, X_Z, 3, nv)
    z1, gu = out_block(X, Z1, nv), work_block(X, W_GU, nv)
    eso_euler(gain3, Z, z1, gu, f_hat, 1.0, s_ddot, dt)  # adrc's ESO, f_hat known


@njit(cache=True)
def step(P, X, q, v, s, s_dot, s_ddot, M):
    """One tick: the law around the guarded actor and the ESO, then their updates."""
    begin(P, X, q, v, s, s_dot, s_ddot)
    estimate(P, X, q, v, s, s_dot)
    finish(P, X, M)
    learn(P, X, s_ddot)
