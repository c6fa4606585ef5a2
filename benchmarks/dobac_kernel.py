"""The fused step of Controllers 1 and 2 and model-aware DOBAC (dobac_pin.control.dobac_kernel)
against the same step composed of the components' compiled equations, the way it was
written before (``composed_step``: a view of the buffers per equation, rbf_layer,
actor_output, critic_evaluate, actor_update...), on UR5 and Panda.

    python benchmarks/dobac_kernel.py [--quick] [--json FILE]

Two figures per controller and arm, each measured in one process, the two steps taken in
turn round after round along the controller's own closed-loop run (the defaults' plant
and reference; the mass matrices and model terms of every tick computed beforehand):

- ``kernel_us``: the step alone, called tick after tick from a compiled loop (no Python,
  no dispatch), the fastest round's mean per tick;
- ``step_over_aba``: benchmarks/controllers.py's ``step_over_aba`` (crba, model terms and
  the kernel from Python, against one pin.aba), with the class's kernel set to each step.

Both steps run the same floating-point operations in the same order; the script checks
that every replayed state buffer is equal bit for bit (tests/test_dobac_kernel.py holds
the closed loops to it). Prints JSON.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
from numba import njit

import dobac_pin as dp
from dobac_pin.control.actor import actor_output, actor_update
from dobac_pin.control.critic import (
    critic_cost,
    critic_evaluate,
    critic_evaluate_per_joint,
    critic_update,
    critic_update_per_joint,
)
from dobac_pin.control.dobac import DobacController
from dobac_pin.control.dobac_kernel import (
    G_A,
    G_BETA,
    G_FEEDFORWARD,
    G_GAMMA,
    G_INV_B2_ACTOR,
    G_INV_B2_CRITIC,
    G_KA1,
    G_KA2,
    G_KA3,
    G_KC1,
    G_KC2,
    G_NA,
    G_NC,
    G_OBSERVER,
    G_PER_JOINT,
    N_GAINS,
    N_P,
    P_CA,
    P_CC,
    P_GAINS,
    P_KV,
    P_OA,
    P_OC,
    P_Q,
    P_R,
    P_SA,
    P_SC,
    X_GU_OBS,
    X_H,
    X_JACC,
    X_K,
    X_LUMPED,
    X_MINV_H,
    X_PHIA,
    X_PHIC,
    X_PULL,
    X_TERMS,
    X_V,
    X_WA,
    X_WC,
    X_X2HAT,
    X_X2T,
    X_XA,
)
from dobac_pin.control.estimator import estimator_update
from dobac_pin.control.law import begin, finish, period, solve_nominal
from dobac_pin.control.layout import (
    F_HAT,
    LAW_QHOME,
    VALUE,
    W_GU,
    W_Z1_DOT,
    WA_NORM,
    WC_NORM,
    XI_HAT,
    Z1,
    U,
    field,
    field2,
    law_params_size,
    law_row,
    out_block,
    out_scalar,
    work_block,
)
from dobac_pin.control.observer import observer_estimate, observer_update
from dobac_pin.control.rbf import rbf_layer, rbf_layer_jacobian, rbf_normalise
from dobac_pin.model.loader import load_arm
from dobac_pin.studies import defaults_for

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import emit, machine  # noqa: E402
from controllers import step_over_aba  # noqa: E402

NAMES = ("controller1", "controller2", "dobac_model")
LOCKS = {"ur5": (), "panda": ("panda_finger_joint1", "panda_finger_joint2")}  # 7 joints


@njit  # not cached: the script is loaded under more than one module name
def composed_estimate(P, X, q, v, M):
    """The estimate composed of the components (the step's before the fused kernel)."""
    nv = v.shape[0]
    hp = law_params_size(nv)
    hx = hp + N_P
    g = field(P, P, hp, P_GAINS, N_GAINS)
    n_a = int(g[G_NA])
    q_home = law_row(P, LAW_QHOME, nv)
    offset, scale = field(P, P, hp, P_OA, 2 * nv), field(P, P, hp, P_SA, 2 * nv)
    xa = field(X, P, hx, X_XA, 2 * nv)
    for j in range(nv):
        xa[j] = ((q[j] - q_home[j]) - offset[j]) / scale[j]
        xa[nv + j] = (v[j] - offset[nv + j]) / scale[nv + j]
    phi_a = field(X, P, hx, X_PHIA, n_a)
    rbf_layer(xa, field2(P, P, hp, P_CA, n_a, 2 * nv), g[G_INV_B2_ACTOR], phi_a)
    actor_output(field2(X, P, hx, X_WA, n_a, nv), phi_a, out_block(X, F_HAT, nv))
    xi_hat = out_block(X, XI_HAT, nv)
    if g[G_OBSERVER] > 0.0:
        observer_estimate(field(X, P, hx, X_H, nv), v, g[G_A], xi_hat)
    else:
        xi_hat[:] = 0.0
    if g[G_FEEDFORWARD] > 0.0:
        minv_h = field(X, P, hx, X_MINV_H, nv)
        solve_nominal(M, field(X, P, hx, X_TERMS, nv), X, minv_h)
        for j in range(nv):
            xi_hat[j] -= minv_h[j]


@njit
def composed_learn(P, X, v):
    """The learning composed of the components (the step's before the fused kernel)."""
    nv = v.shape[0]
    hp = law_params_size(nv)
    hx = hp + N_P
    g = field(P, P, hp, P_GAINS, N_GAINS)
    n_a, n_c = int(g[G_NA]), int(g[G_NC])
    dt = period(P)
    z1, u = out_block(X, Z1, nv), out_block(X, U, nv)
    f_hat, xi_hat = out_block(X, F_HAT, nv), out_block(X, XI_HAT, nv)
    z1_dot, gu = work_block(X, W_Z1_DOT, nv), work_block(X, W_GU, nv)
    per_joint = g[G_PER_JOINT] > 0.0
    Wa = field2(X, P, hx, X_WA, n_a, nv)
    h, x2_hat = field(X, P, hx, X_H, nv), field(X, P, hx, X_X2HAT, nv)
    x2_tilde, lumped = field(X, P, hx, X_X2T, nv), field(X, P, hx, X_LUMPED, nv)
    phi_c, K = field(X, P, hx, X_PHIC, n_c), field(X, P, hx, X_K, n_c)
    jac_c = field2(X, P, hx, X_JACC, n_c, nv)
    centers_c, scale_c = field2(P, P, hp, P_CC, n_c, nv), field(P, P, hp, P_SC, nv)
    xc = field(X, P, hx, X_V, nv)
    rbf_normalise(z1, field(P, P, hp, P_OC, nv), scale_c, xc)
    Q, R = field(P, P, hp, P_Q, nv), field(P, P, hp, P_R, nv)
    phi_a = field(X, P, hx, X_PHIA, n_a)
    K_V = field(P, P, hp, P_KV, nv)
    for j in range(nv):
        x2_tilde[j] = x2_hat[j] - v[j]
        lumped[j] = f_hat[j] + xi_hat[j]
    pull = field(X, P, hx, X_PULL, nv)
    ka1, ka2, ka3 = g[G_KA1], g[G_KA2], g[G_KA3]
    rbf_layer_jacobian(xc, scale_c, centers_c, g[G_INV_B2_CRITIC], phi_c, jac_c)
    if per_joint:
        Wc2 = field2(X, P, hx, X_WC, n_c, nv)
        V = field(X, P, hx, X_V, nv)
        value = critic_evaluate_per_joint(Wc2, phi_c, jac_c, z1_dot, g[G_GAMMA], K, V)
        for j in range(nv):
            pull[j] = K_V[j] * V[j]
        wa2 = actor_update(Wa, phi_a, f_hat, 1.0, x2_tilde, pull, ka1, ka2, ka3, dt, pull)
        critic_update_per_joint(Wc2, z1, u, Q, R, K, g[G_KC1], g[G_KC2], dt)
        wc2 = 0.0
        for i in range(n_c):
            for j in range(nv):
                wc2 += Wc2[i, j] * Wc2[i, j]
    else:
        Wc = field(X, P, hx, X_WC, n_c)
        value = critic_evaluate(Wc, phi_c, jac_c, z1_dot, g[G_GAMMA], K)
        wa2 = actor_update(Wa, phi_a, f_hat, value, x2_tilde, K_V, ka1, ka2, ka3, dt, pull)
        r = critic_cost(z1, u, Q, R)
        wc2 = critic_update(Wc, r, K, g[G_KC1], g[G_KC2], dt)[1]
    estimator_update(x2_hat, v, gu, lumped, g[G_BETA], dt)
    if g[G_OBSERVER] > 0.0 and g[G_FEEDFORWARD] > 0.0:
        gu_obs, minv_h = field(X, P, hx, X_GU_OBS, nv), field(X, P, hx, X_MINV_H, nv)
        for j in range(nv):
            gu_obs[j] = gu[j] - minv_h[j]
        observer_update(h, v, f_hat, gu_obs, g[G_A], dt)
    elif g[G_OBSERVER] > 0.0:
        observer_update(h, v, f_hat, gu, g[G_A], dt)
    X[out_scalar(nv, VALUE)] = value
    X[out_scalar(nv, WA_NORM)] = np.sqrt(wa2)
    X[out_scalar(nv, WC_NORM)] = np.sqrt(wc2)


@njit
def composed_step(P, X, q, v, s, s_dot, s_ddot, M):
    """One tick composed of the components' compiled equations."""
    begin(P, X, q, v, s, s_dot, s_ddot)
    composed_estimate(P, X, q, v, M)
    finish(P, X, M)
    composed_learn(P, X, v)


@njit  # (not cached: it takes the step as an argument)
def replay(step, P, X, Q, V, S, SD, SDD, Ms, terms, o_terms):
    """The ticks of a recorded run through ``step``; each tick's model terms (``terms``,
    rows of nv, or none) written at X[o_terms] first."""
    nv = V.shape[1]
    for k in range(Q.shape[0]):
        if terms.shape[0]:
            for j in range(nv):
                X[o_terms + j] = terms[k, j]
        step(P, X, Q[k], V[k], S[k], SD[k], SDD[k], Ms[k])


def trajectory(name: str, arm, duration: float):
    """A controller, the recorded ticks of its closed-loop run (q, v, s, s', s'', M and
    the model terms per tick) and where its terms lie in X."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        settings = defaults_for(arm)
    reference = settings.build_reference(arm)
    plant = dp.Plant(arm, settings.plant)
    ctl = dp.make_controller(
        name, arm, settings.law, reference, duration, plant=plant, gains=settings.gains
    )
    r = dp.simulate(plant, ctl, reference, duration)
    ticks = [np.ascontiguousarray(a) for a in (r.q, r.v, r.s_ref, r.v_ref, r.a_ref)]
    Ms = np.stack([pin.crba(ctl.model, ctl.data, q) for q in r.q])
    if ctl.terms_rows:
        terms = np.stack(
            [pin.nonLinearEffects(ctl.model, ctl.data, q, v) for q, v in zip(r.q, r.v, strict=True)]
        )
        o_terms = ctl.state_slice("terms").start
    else:
        terms, o_terms = np.zeros((0, arm.nv)), 0
    return ctl, (*ticks, Ms, terms, o_terms), (r.q[0].copy(), r.v[0].copy())


def kernel_us(name: str, arm, duration: float, rounds: int) -> dict[str, float]:
    """us per tick of each step in a compiled loop, fastest of ``rounds`` alternating
    rounds; the two steps' final state buffers compared bit for bit."""
    ctl, args, (q0, v0) = trajectory(name, arm, duration)
    n = args[0].shape[0]
    best = {"composed": np.inf, "fused": np.inf}
    final = {}
    steps = {"composed": composed_step, "fused": type(ctl).kernel}
    for _ in range(rounds + 1):  # the first round compiles
        for key, step in steps.items():
            ctl.reset(0.0, q0, v0)
            t0 = time.perf_counter()
            replay(step, ctl.P, ctl.X, *args)
            best[key] = min(best[key], (time.perf_counter() - t0) / n)
            final[key] = ctl.X.copy()
    return {
        "composed_us": 1e6 * best["composed"],
        "fused_us": 1e6 * best["fused"],
        "speedup": best["composed"] / best["fused"],
        "bit_identical": bool(np.array_equal(final["composed"], final["fused"], equal_nan=True)),
    }


def over_aba(name: str, arm, duration: float, rounds: int) -> dict[str, float]:
    """step_over_aba with the class's kernel the composed step, then the fused one, in
    turn ``rounds`` times; the fastest of each."""
    fused = DobacController.kernel
    out = {"composed": [], "fused": []}
    try:
        for _ in range(rounds):
            for key, step in (("composed", composed_step), ("fused", fused)):
                DobacController.kernel = staticmethod(step)
                out[key].append(step_over_aba(arm, duration, 1, names=[name])[name])
    finally:
        DobacController.kernel = staticmethod(fused)
    best = {k: min(rows, key=lambda row: row["step_us"]) for k, rows in out.items()}
    return {
        "composed_step_us": best["composed"]["step_us"],
        "fused_step_us": best["fused"]["step_us"],
        "aba_us": min(best["composed"]["aba_us"], best["fused"]["aba_us"]),
        "composed_over_aba": best["composed"]["ratio"],
        "fused_over_aba": best["fused"]["ratio"],
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a short trajectory, few rounds")
    parser.add_argument("--json", type=Path, help="also write the results to this JSON file")
    args = parser.parse_args(argv)
    duration, rounds = (0.1, 2) if args.quick else (1.0, 7)
    out: dict = {"machine": machine(), "quick": args.quick, "trajectory_s": duration, "arms": {}}
    for robot in ("ur5", "panda"):
        arm = load_arm(robot, lock=LOCKS[robot])
        rows = out["arms"][robot] = {}
        for name in NAMES:
            rows[name] = {
                **kernel_us(name, arm, duration, rounds),
                **over_aba(name, arm, duration, rounds),
            }
            row = rows[name]
            print(
                f"{robot:<6}{name:<13} kernel {row['composed_us']:.3f} -> {row['fused_us']:.3f} us"
                f" (x{row['speedup']:.2f}, identical {row['bit_identical']}), step / aba"
                f" {row['composed_over_aba']:.2f} -> {row['fused_over_aba']:.2f}",
                file=sys.stderr,
            )
    return emit(out, args.json)


if __name__ == "__main__":
    sys.exit(main())
