"""The compiled step of Controllers 1 and 2 and of model-aware DOBAC (:mod:`.dobac`), in one
pass over the flat arrays: the equations of :mod:`.rbf`, :mod:`.actor`, :mod:`.critic`,
:mod:`.observer` and :mod:`.estimator`, each value by the same floating-point operations
in the same order as those functions (the outputs are theirs bit for bit:
tests/test_dobac_kernel.py replays the step composed of them against this one).

What it does differently is what it costs besides the arithmetic, which in a step
composed of the component functions was as much again:

- no calls: the law's :func:`~.law.begin`, :func:`~.law.finish` and the parts below are
  inlined (a compiled call takes and drops a reference to every array it is given);
- no views: each field is an offset into P or X read once from the header, and the loops
  index the buffers there with unsigned integers (a view takes a reference too, and a
  signed index is tested for Python's negative wrap-around at every access, a test that
  also keeps the compiler from vectorising the loop);
- the actor's squared distances accumulate input after input over all its nodes (each
  node's sum in the order of the inputs, as :func:`~.rbf.rbf_layer`), over its centres
  stored transposed, (n_in, n_nodes), in the derived tail of P (:func:`derived_params`):
  the loop over the nodes reads contiguous memory and vectorises;
- each joint's f_hat = Wa^T phi sums in a register, and the critic's layer, its
  Jacobian and K are computed node after node in one loop.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .law import begin, finish, solve_nominal
from .layout import (
    F_HAT,
    LAW_DT,
    LAW_QHOME,
    N_LAW_SCALARS,
    VALUE,
    W_GU,
    W_Z1_DOT,
    WA_NORM,
    WC_NORM,
    XI_HAT,
    Z1,
    Layout,
    U,
    law_params_size,
    out_scalar,
    out_size,
)

# The gains vector, the first field of the own parameters.
G_A, G_BETA, G_KC1, G_KC2, G_KA1, G_KA2, G_KA3, G_GAMMA = range(8)
G_INV_B2_ACTOR, G_INV_B2_CRITIC, G_OBSERVER, G_NA, G_NC, G_PER_JOINT = range(8, 14)
G_FEEDFORWARD, N_GAINS = range(14, 16)
# Field indices of the own parameters and state (see dobac_layouts).
P_GAINS, P_Q, P_R, P_KV, P_CA, P_OA, P_SA, P_CC, P_OC, P_SC, N_P = range(11)
X_WA, X_WC, X_H, X_X2HAT, X_XA, X_X2T, X_LUMPED, X_PHIA, X_PHIC, X_K, X_JACC, X_V, X_PULL = range(
    13
)
X_TERMS, X_MINV_H, X_GU_OBS = range(13, 16)  # model-aware DOBAC only (feedforward=True)


def dobac_layouts(
    n_a: int, n_c: int, nv: int, per_joint: bool = False, feedforward: bool = False
) -> tuple[Layout, Layout]:
    """The own parameters and the own state of Controllers 1 and 2 (in the order of the
    P_* and X_* field indices), and of model-aware DOBAC (``feedforward``: three more
    state fields, the nominal h the model terms write, M^-1 h and the observer's input)."""
    params = Layout(
        (
            ("gains", N_GAINS),
            ("Q", nv),
            ("R", nv),
            ("K_V", nv),
            ("actor_centers", (n_a, 2 * nv)),
            ("actor_offset", 2 * nv),
            ("actor_scale", 2 * nv),
            ("critic_centers", (n_c, nv)),
            ("critic_offset", nv),
            ("critic_scale", nv),
        )
    )
    state = Layout(
        (
            ("Wa", (n_a, nv)),
            ("Wc", (n_c, nv) if per_joint else n_c),
            ("h", nv),
            ("x2_hat", nv),
            # scratch of the step
            ("xa", 2 * nv),  # the actor's input [q - q_home; v], normalised
            ("x2_tilde", nv),
            ("lumped", nv),
            ("phi_a", n_a),
            ("phi_c", n_c),
            ("K", n_c),
            ("jac_c", (n_c, nv)),
            ("V", nv),  # the critic's input z1 normalised, then (per joint) V_j
            ("pull", nv),  # (per joint) K_V V_j, then the actor update's pull
            *((("terms", (1, nv)), ("minv_h", nv), ("gu_obs", nv)) if feedforward else ()),
        )
    )
    return params, state


def derived_params(actor_centers: np.ndarray) -> np.ndarray:
    """The tail of P the step reads after the own parameters (derived from them at
    construction, not part of the layout, so neither saved nor loaded): the actor's
    centres (n_nodes, n_in) transposed to (n_in, n_nodes), flat."""
    return np.ascontiguousarray(np.asarray(actor_centers, dtype=float).T).ravel()


@njit(cache=True, inline="always")
def _at(P, header, k):
    """The offset field k starts at (the header at P[header])."""
    return int(P[header + k])


@njit(cache=True, inline="always")
def _u(index):
    """An index as unsigned: numba indexes with it directly, where a signed index is
    first tested for a negative value (Python's wrap-around), a test per access that
    also keeps the compiler from vectorising the loop. Every index here is >= 0."""
    return np.uint64(index)


@njit(cache=True, inline="always")
def estimate(P, X, q, v, M):
    """f_hat = Wa^T phi_a([q - q_home; v]) and, for Controller 1, xi_hat = h + a v
    (model-aware DOBAC: xi_hat = h + a v - M^-1 h_nom), into out."""
    nv = v.shape[0]
    n_in = 2 * nv
    hp = law_params_size(nv)
    hx = hp + N_P
    og = _at(P, hp, P_GAINS)
    n_a = int(P[_u(og + G_NA)])
    inv_b2 = P[_u(og + G_INV_B2_ACTOR)]
    o_home = N_LAW_SCALARS + LAW_QHOME * nv
    o_off, o_sc = _at(P, hp, P_OA), _at(P, hp, P_SA)
    o_xa, o_phi, o_wa = _at(P, hx, X_XA), _at(P, hx, X_PHIA), _at(P, hx, X_WA)
    o_ct = P.shape[0] - n_in * n_a  # the centres transposed, (n_in, n_a): derived_params
    o_f, o_xi = F_HAT * nv, XI_HAT * nv
    # The input, normalised once: (x - offset) / scale (rbf_normalise).
    for j in range(nv):
        x = (q[j] - P[_u(o_home + j)]) - P[_u(o_off + j)]
        X[_u(o_xa + j)] = x / P[_u(o_sc + j)]
    for j in range(nv):
        x = v[j] - P[_u(o_off + nv + j)]
        X[_u(o_xa + nv + j)] = x / P[_u(o_sc + nv + j)]
    # The squared distances, input after input over all the nodes (rbf_layer's sums),
    # then phi_i = exp(-inv_b2 |xn - c_i|^2).
    for i in range(n_a):
        X[_u(o_phi + i)] = 0.0
    for k in range(n_in):
        x = X[_u(o_xa + k)]
        row = o_ct + k * n_a
        for i in range(n_a):
            d = x - P[_u(row + i)]
            X[_u(o_phi + i)] += d * d
    for i in range(n_a):
        X[_u(o_phi + i)] = np.exp(-inv_b2 * X[_u(o_phi + i)])
    # f_hat = Wa^T phi (actor_output: each joint's sum in the order of the nodes).
    for j in range(nv):
        acc = 0.0
        for i in range(n_a):
            acc += X[_u(o_wa + i * nv + j)] * X[_u(o_phi + i)]
        X[_u(o_f + j)] = acc
    if P[_u(og + G_OBSERVER)] > 0.0:  # xi_hat = h + a v (observer_estimate)
        a, o_h = P[_u(og + G_A)], _at(P, hx, X_H)
        for j in range(nv):
            X[_u(o_xi + j)] = X[_u(o_h + j)] + a * v[j]
    else:
        for j in range(nv):
            X[_u(o_xi + j)] = 0.0
    if P[_u(og + G_FEEDFORWARD)] > 0.0:  # the nominal h_nom as feed-forward: xi_hat -= M^-1 h_nom
        o_t, o_m = _at(P, hx, X_TERMS), _at(P, hx, X_MINV_H)
        solve_nominal(M, X[o_t : o_t + nv], X, X[o_m : o_m + nv])
        for j in range(nv):
            X[_u(o_xi + j)] -= X[_u(o_m + j)]


@njit(cache=True, inline="always")
def learn(P, X, v):
    """Critic, actor, estimator and observer over one period, from this tick's values
    (the applied g u, after the law's saturation)."""
    nv = v.shape[0]
    hp = law_params_size(nv)
    hx = hp + N_P
    og = _at(P, hp, P_GAINS)
    n_a, n_c = int(P[_u(og + G_NA)]), int(P[_u(og + G_NC)])
    dt = P[LAW_DT]
    o_z1, o_u, o_f, o_xi = Z1 * nv, U * nv, F_HAT * nv, XI_HAT * nv
    o_zd = out_size(nv) + W_Z1_DOT * nv
    o_gu = out_size(nv) + W_GU * nv
    per_joint = P[_u(og + G_PER_JOINT)] > 0.0
    o_wa, o_wc = _at(P, hx, X_WA), _at(P, hx, X_WC)
    o_h, o_x2 = _at(P, hx, X_H), _at(P, hx, X_X2HAT)
    o_x2t, o_lump = _at(P, hx, X_X2T), _at(P, hx, X_LUMPED)
    o_phia, o_phic, o_k = _at(P, hx, X_PHIA), _at(P, hx, X_PHIC), _at(P, hx, X_K)
    o_jac, o_v, o_pull = _at(P, hx, X_JACC), _at(P, hx, X_V), _at(P, hx, X_PULL)
    o_cc, o_oc, o_sc = _at(P, hp, P_CC), _at(P, hp, P_OC), _at(P, hp, P_SC)
    o_q, o_r, o_kv = _at(P, hp, P_Q), _at(P, hp, P_R), _at(P, hp, P_KV)
    gamma, inv_b2 = P[_u(og + G_GAMMA)], P[_u(og + G_INV_B2_CRITIC)]
    # The critic's input xc = (z1 - offset) / scale (rbf_normalise), read by its layer
    # alone before any V_j; x2_tilde and the lumped estimate.
    for j in range(nv):
        X[_u(o_v + j)] = (X[_u(o_z1 + j)] - P[_u(o_oc + j)]) / P[_u(o_sc + j)]
        X[_u(o_x2t + j)] = X[_u(o_x2 + j)] - v[j]
        X[_u(o_lump + j)] = X[_u(o_f + j)] + X[_u(o_xi + j)]
    # Critic, Eqs. (11)-(15): phi_c, d phi_c / d z1 (rbf_layer_jacobian) and
    # K = jac z1' - gamma phi_c (critic_evaluate), node by node.
    two_b2 = -2.0 * inv_b2
    for i in range(n_c):
        c, jac = o_cc + i * nv, o_jac + i * nv
        dist = 0.0
        for k in range(nv):
            d = X[_u(o_v + k)] - P[_u(c + k)]
            X[_u(jac + k)] = d
            dist += d * d
        p = np.exp(-inv_b2 * dist)
        X[_u(o_phic + i)] = p
        acc = 0.0
        for k in range(nv):
            dk = X[_u(jac + k)] * (two_b2 * p / P[_u(o_sc + k)])
            X[_u(jac + k)] = dk
            acc += dk * X[_u(o_zd + k)]
        X[_u(o_k + i)] = acc - gamma * p
    ka1, ka2, ka3 = P[_u(og + G_KA1)], P[_u(og + G_KA2)], P[_u(og + G_KA3)]
    kc1, kc2 = P[_u(og + G_KC1)], P[_u(og + G_KC2)]
    if per_joint:  # one critic per joint; the actor pulled by K_V[j] V_j
        value = 0.0  # V_j = Wc[:, j]^T phi (critic_evaluate_per_joint), their sum
        for j in range(nv):
            acc = 0.0
            for i in range(n_c):
                acc += X[_u(o_wc + i * nv + j)] * X[_u(o_phic + i)]
            X[_u(o_v + j)] = acc
            value += acc
        for j in range(nv):  # the pull K_V[j] V_j, at an actor value of 1
            X[_u(o_pull + j)] = P[_u(o_kv + j)] * X[_u(o_v + j)] * 1.0
    else:
        value = 0.0  # V_hat = Wc^T phi (critic_evaluate)
        for i in range(n_c):
            value += X[_u(o_wc + i)] * X[_u(o_phic + i)]
        for j in range(nv):
            X[_u(o_pull + j)] = P[_u(o_kv + j)] * value
    # The actor, Eq. (22) (actor_update): its pull, then Wa and ||Wa||_F^2.
    for j in range(nv):
        e_a = X[_u(o_pull + j)] + X[_u(o_f + j)]
        X[_u(o_pull + j)] = ka1 * e_a + ka3 * X[_u(o_x2t + j)]
    wa2 = 0.0
    for i in range(n_a):
        m_phi = -X[_u(o_phia + i)]
        row = o_wa + i * nv
        for j in range(nv):
            old = X[_u(row + j)]
            w = old + dt * (m_phi * X[_u(o_pull + j)] - ka2 * old)
            X[_u(row + j)] = w
            wa2 += w * w
    wc2 = 0.0
    if per_joint:  # critic_update_per_joint, then ||Wc||^2 row after row
        for j in range(nv):
            z, u = X[_u(o_z1 + j)], X[_u(o_u + j)]
            e = P[_u(o_q + j)] * z * z + P[_u(o_r + j)] * u * u
            for i in range(n_c):
                e += X[_u(o_wc + i * nv + j)] * X[_u(o_k + i)]
            m_e = -kc1 * e
            for i in range(n_c):
                at = _u(o_wc + i * nv + j)
                X[at] += dt * (m_e * X[_u(o_k + i)] - kc2 * X[at])
        for i in range(n_c * nv):
            wc2 += X[_u(o_wc + i)] * X[_u(o_wc + i)]
    else:  # r (critic_cost), e_c and Eq. (16) (critic_update)
        r = 0.0
        for j in range(nv):
            z, u = X[_u(o_z1 + j)], X[_u(o_u + j)]
            r += P[_u(o_q + j)] * z * z + P[_u(o_r + j)] * u * u
        e_c = r
        for i in range(n_c):
            e_c += X[_u(o_wc + i)] * X[_u(o_k + i)]
        m_e = -kc1 * e_c
        for i in range(n_c):
            old = X[_u(o_wc + i)]
            w = old + dt * (m_e * X[_u(o_k + i)] - kc2 * old)
            X[_u(o_wc + i)] = w
            wc2 += w * w
    # The serial-parallel estimator, Eq. (20) (estimator_update).
    beta = P[_u(og + G_BETA)]
    for j in range(nv):
        x2 = X[_u(o_x2 + j)]
        rate = X[_u(o_gu + j)] + X[_u(o_lump + j)] - beta * (x2 - v[j])
        X[_u(o_x2 + j)] = x2 + dt * rate
    if P[_u(og + G_OBSERVER)] > 0.0:  # Eq. (7) (observer_update)
        a = P[_u(og + G_A)]
        m_a = -a
        o_obs = o_gu
        if P[_u(og + G_FEEDFORWARD)] > 0.0:  # on f_r = f + d + M^-1 h_nom: g u - M^-1 h_nom
            o_m, o_obs = _at(P, hx, X_MINV_H), _at(P, hx, X_GU_OBS)
            for j in range(nv):
                X[_u(o_obs + j)] = X[_u(o_gu + j)] - X[_u(o_m + j)]
        for j in range(nv):
            h = X[_u(o_h + j)]
            rate = m_a * (h + a * v[j]) - a * (X[_u(o_f + j)] + X[_u(o_obs + j)])
            X[_u(o_h + j)] = h + dt * rate
    X[out_scalar(nv, VALUE)] = value
    X[out_scalar(nv, WA_NORM)] = math.sqrt(wa2)
    X[out_scalar(nv, WC_NORM)] = math.sqrt(wc2)


@njit(cache=True)
def step(P, X, q, v, s, s_dot, s_ddot, M):
    """One tick of Controller 1 or 2 (or model-aware DOBAC): the law around the
    actor-critic and the observer."""
    begin(P, X, q, v, s, s_dot, s_ddot)
    estimate(P, X, q, v, M)
    finish(P, X, M)
    learn(P, X, v)
