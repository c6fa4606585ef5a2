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

from .arm import symmetrized
from .controllers import DobacController, TrackingController, dobac_step
from .exceptions import ConfigError, DivergenceError
from .plant import Plant, rk4_stage, rk4_start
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
def _log_tick(k, a, M, tau, v_next, q_next, max_velocity, lumped_true):
    """lumped_true[k] = a - M^-1 tau (M from its upper triangle); returns the index of a
    diverged joint, or -1."""
    if np.all(np.isfinite(tau)):
        lumped_true[k] = a - np.linalg.solve(symmetrized(M), tau)
    else:  # a non-finite torque: the run stops below, its last row says so
        lumped_true[k] = np.nan
    for j in range(v_next.shape[0]):
        if not (abs(v_next[j]) <= max_velocity):  # also catches NaN
            return j
    for j in range(q_next.shape[0]):
        if not np.isfinite(q_next[j]):
            return 0
    return -1


@njit(cache=True)
def _dobac_tick(k, t, dt, P, Wa, Wc, h, x2, q, S, v, SD, SDD, M, work, out, B, E,
                smoothing, limit, Q, V, T, D):  # fmt: skip
    """The controller's step (reference row k of S, SD, SDD), the plant's torque
    saturation, the tick's log rows and RK4 stage 0, fused into one compiled call (the
    same functions the generic loop calls)."""
    dobac_step(P, Wa, Wc, h, x2, q, S[k], v, SD[k], SDD[k], M, work, out)
    for j in range(v.shape[0]):
        Q[k, j] = q[j]
        V[k, j] = v[j]
        T[k, j] = min(max(out[j], -limit[j]), limit[j])
    D[k] = out
    rk4_start(dt, t, B, q, v, T[k], E, smoothing)


@njit(cache=True)
def _finish_tick(k, t, dt, B, a, a1, M, E, smoothing, max_velocity, L, q, v):
    """RK4's last stage into (q, v), the ground truth f + d of the tick, and the
    divergence check (index of the bad joint, or -1)."""
    rk4_stage(4, dt, t, B, a, E, smoothing)
    if np.all(np.isfinite(B[6])):
        L[k] = a1 - np.linalg.solve(symmetrized(M), B[6])
    else:  # a non-finite torque: the run stops below, its last row says so
        L[k] = np.nan
    q[:] = B[0]
    v[:] = B[1]
    for j in range(B.shape[1]):
        if not (abs(B[1, j]) <= max_velocity):
            return j
    for j in range(B.shape[1]):
        if not np.isfinite(B[0, j]):
            return 0
    return -1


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
    tick as two compiled calls around the four ABA calls (the same compiled functions as
    the generic loop, which ``fused=False`` forces; the results are identical).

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
    S, SD, SDD = (
        np.ascontiguousarray(x, dtype=float).reshape(n, nv)
        for x in reference_table(reference, t_all)
    )
    q = arm.configuration(S[0]) if q0 is None else np.asarray(q0, dtype=float).copy()
    v = SD[0].copy() if v0 is None else np.asarray(v0, dtype=float).copy()

    Q, V, T = np.empty((n, nq)), np.empty((n, nv)), np.empty((n, nv))
    D = np.empty((n, controller.out.shape[0]))
    L = np.empty((n, nv))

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
    if fused and _fused(plant, controller):
        return _simulate_fused(plant, controller, S, SD, SDD, q, v, Q, V, T, D, L, record,
                               max_velocity, progress, every)  # fmt: skip
    advance = plant.stepper(dt)
    for k in range(n):
        t = k * dt
        tau = controller.compute(t, q, v, ReferenceSample(S[k], SD[k], SDD[k]))
        applied = plant.applied_torque(tau)
        q_next, v_next, a = advance(t, q, v, applied)
        Q[k], V[k], T[k], D[k] = q, v, applied, controller.out
        bad = _log_tick(k, a, controller.M, applied, v_next, q_next, max_velocity, L)
        if bad >= 0:
            raise DivergenceError(
                t + dt, names[bad], "velocity", float(v_next[bad]), result=record(k + 1)
            )
        q, v = q_next, v_next
        if progress is not None and (k % every == 0 or k == n - 1):
            progress(k + 1, n)
    return record(n)


def _simulate_fused(plant, ctrl, S, SD, SDD, q, v, Q, V, T, D, L, record, max_velocity,
                    progress, every):  # fmt: skip
    arm, dt, n = ctrl.arm, ctrl.dt, len(S)
    model, data = arm.model, arm.data
    pm, pdata, E, sm = plant.model, plant.data, plant.E, plant.smoothing
    limit = plant.effort_limit if plant.saturate else np.full(arm.nv, np.inf)
    B = plant._B
    qs, vs, tau_eff = B[2], B[3], B[7]
    P, work, out = ctrl._P, ctrl._work, ctrl.out
    q, v = np.array(q, dtype=float), np.array(v, dtype=float)  # updated in place each tick
    actor, critic, estimator = ctrl.actor, ctrl.critic, ctrl.estimator
    observer = ctrl.observer
    for k in range(n):
        t = k * dt
        M = pin.crba(model, data, q)
        h = observer.h if observer is not None else ctrl._h_off
        _dobac_tick(k, t, dt, P, actor.Wa, critic.Wc, h, estimator.x2_hat, q, S, v, SD, SDD, M,
                    work, out, B, E, sm, limit, Q, V, T, D)  # fmt: skip
        a1 = pin.aba(pm, pdata, qs, vs, tau_eff)
        rk4_stage(1, dt, t, B, a1, E, sm)
        a = pin.aba(pm, pdata, qs, vs, tau_eff)
        rk4_stage(2, dt, t, B, a, E, sm)
        a = pin.aba(pm, pdata, qs, vs, tau_eff)
        rk4_stage(3, dt, t, B, a, E, sm)
        a = pin.aba(pm, pdata, qs, vs, tau_eff)
        bad = _finish_tick(k, t, dt, B, a, a1, M, E, sm, max_velocity, L, q, v)
        if bad >= 0:
            raise DivergenceError(t + dt, arm.joint_names[bad], "velocity", float(B[1, bad]),
                                  result=record(k + 1))  # fmt: skip
        if progress is not None and (k % every == 0 or k == n - 1):
            progress(k + 1, n)
    ctrl.M = M
    return record(n)
