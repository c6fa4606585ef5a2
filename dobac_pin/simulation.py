"""The closed loop: the one place where the controller and the plant meet.

At each tick t[k] = k dt the controller reads the measured (q, v) and the reference and
returns a torque; the plant holds it over [t[k], t[k+1]) and integrates. The loop logs
the ground truth of the lumped term, f + d = v' - g tau with g = M^-1 of the controller's
nominal model, which the controller never sees.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pinocchio as pin
from numba import njit

from .arm import NOT_POSITIVE_DEFINITE, SOLVED, spd_solve
from .controllers import (
    G_DT,
    G_NA,
    G_NC,
    DobacController,
    TrackingController,
    dobac_step,
    out_size,
    state_out,
)
from .exceptions import ConfigError, DivergenceError, ModelError
from .plant import E_LIMIT, Plant, rk4_finish, rk4_stage, rk4_start
from .reference import Reference, ReferenceSample
from .result import SimulationResult


def reference_table(reference: Reference, t: np.ndarray):
    """s, s', s'' at every time of t, shape (n, nv) each (vectorised where the
    reference offers ``sample_many``)."""
    many = getattr(reference, "sample_many", None)
    if many is not None:
        return many(t)
    samples = [reference.sample(float(x)) for x in t]
    return tuple(np.array([getattr(r, k) for r in samples]) for k in ("s", "s_dot", "s_ddot"))


@njit(cache=True)
def log_layout(nq, nv, nd):
    """Column offsets of a run's log, one row per tick: s, s', s'', q, v, the applied
    torque, the controller's ``out`` (nd columns), the true f + d; and the row width."""
    o_q = 3 * nv
    o_v = o_q + nq
    o_t = o_v + nv
    o_d = o_t + nv
    o_l = o_d + nd
    return 0, nv, 2 * nv, o_q, o_v, o_t, o_d, o_l, o_l + nv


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
def _log_tick(a, M, tau, W, lumped_true, q_next, v_next, max_velocity):
    """The generic loop's log of a tick: the true f + d, and the divergence check."""
    lumped_truth(a, M, tau, W, lumped_true)
    return diverged(q_next, v_next, max_velocity)


@njit(cache=True)
def _dobac_tick(k, t, P, X, LOG, M, B, E):
    """Tick k of the fused loop, state (q, v) in rows 0 and 1 of the plant's buffer B:
    the controller's step on row k of the log's reference, the plant's torque
    saturation, the tick's log entries and RK4 stage 0 (the generic loop's functions)."""
    nv = B.shape[1]
    o = state_out(int(P[G_NA]), int(P[G_NC]), nv)
    out = X[o : o + out_size(nv)]
    row = LOG[k]
    o_s, o_sd, o_sdd, o_q, o_v, o_t, o_d, _, _ = log_layout(nv, nv, out.shape[0])
    q, v = B[0], B[1]
    dobac_step(P, X, q, v, row[o_s : o_s + nv], row[o_sd : o_sd + nv], row[o_sdd : o_sdd + nv], M)
    for j in range(nv):
        row[o_q + j] = q[j]
        row[o_v + j] = v[j]
        row[o_t + j] = min(max(out[j], -E[E_LIMIT, j]), E[E_LIMIT, j])
    row[o_d : o_d + out.shape[0]] = out
    rk4_start(P[G_DT], t, B, q, v, row[o_t : o_t + nv], E)


@njit(cache=True)
def _finish_tick(k, h, B, a, a1, M, LOG, W, max_velocity):
    """RK4's last stage into rows 0 and 1 of B, the tick's true f + d, and the
    divergence check (index of the bad joint, or -1)."""
    rk4_finish(h, B, a)
    nv = B.shape[1]
    o_l = LOG.shape[1] - nv
    lumped_truth(a1, M, B[6], W, LOG[k, o_l:])
    return diverged(B[0], B[1], max_velocity)


def _fused(plant: Plant, controller: TrackingController) -> bool:
    """Whether the fused compiled loop applies (and gives the generic loop's numbers)."""
    return (
        type(controller) is DobacController and type(plant) is Plant  # not a wrapped plant
        and controller.euclidean and plant.vector_space
        and plant._disturbance_fn is None and plant.config.integrator == "rk4"
        and plant.config.substeps == 1
    )  # fmt: skip


def simulate(
    plant: Plant,
    controller: TrackingController,
    reference: Reference,
    duration: float,
    q0: np.ndarray | None = None,
    v0: np.ndarray | None = None,
    max_velocity: float = 1e3,
    progress: Callable[[int, int], None] | None = None,
    fused: bool = True,
) -> SimulationResult:
    """Run the closed loop for ``duration`` seconds at the controller's period.

    ``fused``: for Controllers 1 and 2 on arms of revolute and prismatic joints, run each
    tick as five small compiled calls between crba and the four ABA calls (the same
    compiled functions as the generic loop, which ``fused=False`` forces; the results
    are identical).

    The run starts on the reference (q0 = q_ref(0), v0 = s_dot(0)) unless q0, v0 are
    given. It stops with :class:`DivergenceError` (carrying the trajectory so far) when a
    state goes non-finite or a velocity exceeds ``max_velocity`` [rad/s or m/s].
    """
    arm = controller.arm
    dt = controller.dt
    if not (math.isfinite(duration) and duration > 0):
        raise ConfigError("duration", duration, "must be finite and > 0 [s]")
    if duration < dt:
        raise ConfigError("duration", duration, f"is shorter than one control period ({dt} s)")
    if not max_velocity > 0:
        raise ConfigError("max_velocity", max_velocity, "must be > 0")
    n = int(round(duration / dt))
    nq, nv = arm.nq, arm.nv
    t_all = np.arange(n) * dt
    nd = controller.out.shape[0]
    o_s, o_sd, o_sdd, o_q, o_v, o_t, o_d, o_l, width = log_layout(nq, nv, nd)
    LOG = np.empty((n, width))  # one row per tick (log_layout); the views below name it
    S, SD, SDD = LOG[:, o_s:o_sd], LOG[:, o_sd:o_sdd], LOG[:, o_sdd:o_q]
    Q, V, T = LOG[:, o_q:o_v], LOG[:, o_v:o_t], LOG[:, o_t:o_d]
    D, L = LOG[:, o_d:o_l], LOG[:, o_l:]
    for view, x in zip((S, SD, SDD), reference_table(reference, t_all), strict=True):
        view[...] = np.asarray(x, dtype=float).reshape(n, nv)
    q = arm.configuration(S[0]) if q0 is None else np.asarray(q0, dtype=float).copy()
    v = SD[0].copy() if v0 is None else np.asarray(v0, dtype=float).copy()

    def record(k: int) -> SimulationResult:
        if plant.vector_space:
            q_ref = arm.q_home + S[:k]
        else:
            q_ref = np.array([arm.configuration(s) for s in S[:k]]).reshape(k, nq)
        d = D[:k]
        f_hat, xi_hat = d[:, 2 * nv : 3 * nv], d[:, 3 * nv : 4 * nv]
        return SimulationResult(
            t=t_all[:k].copy(), q=Q[:k].copy(), v=V[:k].copy(), tau=T[:k].copy(),
            q_ref=q_ref, s_ref=S[:k].copy(), v_ref=SD[:k].copy(), a_ref=SDD[:k].copy(),
            e=d[:, 4 * nv : 5 * nv].copy(), lumped_true=L[:k].copy(),
            lumped_hat=f_hat + xi_hat, f_hat=f_hat.copy(), xi_hat=xi_hat.copy(),
            value=d[:, 5 * nv].copy(), wa_norm=d[:, 5 * nv + 1].copy(),
            wc_norm=d[:, 5 * nv + 2].copy(),
            saturated=np.any(T[:k] != d[:, nv : 2 * nv], axis=1),
            controller=controller.name, robot=arm.name, dt=dt,
            joint_names=tuple(arm.joint_names), meta={"duration": duration},
        )  # fmt: skip

    controller.reset(0.0, q, v)
    names = arm.joint_names
    every = max(1, n // 100)
    W = np.empty((nv + 1, nv))  # scratch of lumped_truth
    if fused and _fused(plant, controller):
        return _simulate_fused(plant, controller, LOG, W, q, v, record, max_velocity, progress,
                               every)  # fmt: skip
    advance = plant.stepper(dt)
    for k in range(n):
        t = k * dt
        tau = controller.compute(t, q, v, ReferenceSample(S[k], SD[k], SDD[k]))
        applied = plant.applied_torque(tau)
        q_next, v_next, a = advance(t, q, v, applied)
        Q[k], V[k], T[k], D[k] = q, v, applied, controller.out
        bad = _log_tick(a, controller.M, T[k], W, L[k], q_next, v_next, max_velocity)
        if bad >= 0:
            raise DivergenceError(
                t + dt, names[bad], "velocity", float(v_next[bad]), result=record(k + 1)
            )
        q, v = q_next, v_next
        if progress is not None and (k % every == 0 or k == n - 1):
            progress(k + 1, n)
    return record(n)


def _simulate_fused(plant, ctrl, LOG, W, q, v, record, max_velocity, progress, every):
    """The generic loop's tick as crba, the controller's step with RK4 stage 0, then ABA
    and a stage three times, ABA and the last stage with the log: five compiled calls
    with few arguments each (numba's per-call cost is most of a 2-DOF tick)."""
    arm, dt, n = ctrl.arm, ctrl.dt, LOG.shape[0]
    model, data, crba, aba = arm.model, arm.data, pin.crba, pin.aba
    pm, pdata, E = plant.model, plant.data, plant.E
    B = np.zeros_like(plant._B)  # this run's own: a callback may use the plant meanwhile
    qs, vs, tau_eff = B[2], B[3], B[7]
    P, X = ctrl._P, ctrl._X
    B[0], B[1] = q, v  # the state lives in rows 0 and 1 of B
    q = B[0]
    for k in range(n):
        t = k * dt
        M = crba(model, data, q)
        _dobac_tick(k, t, P, X, LOG, M, B, E)
        a1 = aba(pm, pdata, qs, vs, tau_eff)
        rk4_stage(1, dt, t, B, a1, E)
        a = aba(pm, pdata, qs, vs, tau_eff)
        rk4_stage(2, dt, t, B, a, E)
        a = aba(pm, pdata, qs, vs, tau_eff)
        rk4_stage(3, dt, t, B, a, E)
        a = aba(pm, pdata, qs, vs, tau_eff)
        bad = _finish_tick(k, dt, B, a, a1, M, LOG, W, max_velocity)
        if bad >= 0:
            raise DivergenceError(t + dt, arm.joint_names[bad], "velocity", float(B[1, bad]),
                                  result=record(k + 1))  # fmt: skip
        if progress is not None and (k % every == 0 or k == n - 1):
            progress(k + 1, n)
    ctrl.M = M
    return record(n)
