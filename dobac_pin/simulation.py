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
from numba import njit

from .arm import symmetrized
from .controllers import TrackingController
from .exceptions import ConfigError, DivergenceError
from .plant import Plant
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
    lumped_true[k] = a - np.linalg.solve(symmetrized(M), tau)
    for j in range(v_next.shape[0]):
        if not (abs(v_next[j]) <= max_velocity):  # also catches NaN
            return j
    for j in range(q_next.shape[0]):
        if not np.isfinite(q_next[j]):
            return 0
    return -1


def simulate(
    plant: Plant,
    controller: TrackingController,
    reference: Reference,
    duration: float,
    q0: np.ndarray | None = None,
    v0: np.ndarray | None = None,
    max_velocity: float = 1e3,
    progress: Callable[[int, int], None] | None = None,
) -> SimulationResult:
    """Run the closed loop for ``duration`` seconds at the controller's period.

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
