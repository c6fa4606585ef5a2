"""Batched rollouts: N independent closed loops advanced together.

The runs share the arm's nominal model, the reference, the control period and the
duration; they may differ in controller gains and open choices (same RBF sizes), in the
plant's friction, disturbance and payloads, and in the initial state. Each tick, every
controller runs the same compiled step as a single run (:func:`controllers.dobac_step`),
and the plants advance with one ``pin.abaInParallel`` call per RK4 stage for each group of
runs sharing a true model (a ModelPool each). The result is one
:class:`SimulationResult` per run, equal to the same run made alone (to rounding: ABA
in parallel and one call at a time agree to ~1e-14).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numba import njit, prange

from .arm import Arm
from .config import DobacConfig
from .controllers import DobacController, dobac_step, make_controller, state_out
from .exceptions import ConfigError
from .plant import E_LIMIT, Plant, PlantConfig, rk4_stage
from .reference import Reference
from .result import SimulationResult
from .simulation import diverged, lumped_truth, reference_table


@dataclass(frozen=True)
class BatchRun:
    """One run of a batch: Controller 1 or 2, its gains, its true plant, its start."""

    controller: str = "controller1"
    config: DobacConfig | None = None  # None: the batch's base config
    plant: PlantConfig | None = None  # None: the batch's base plant
    q0: tuple[float, ...] | None = None  # None: on the reference
    v0: tuple[float, ...] | None = None


@njit(cache=True, parallel=True)
def _controllers(P, X, Q, V, s, s_dot, s_ddot, M):
    for r in prange(P.shape[0]):
        dobac_step(P[r], X[r], Q[r], V[r], s, s_dot, s_ddot, M[r])


@njit(cache=True, parallel=True)
def _start(h, t, B, Q, V, out, E, nv):
    """Load each run's state and its applied (saturated) torque; prepare RK4 stage 0."""
    for r in prange(B.shape[1]):
        for j in range(nv):
            B[0, r, j] = Q[r, j]
            B[1, r, j] = V[r, j]
            u = out[r, j]
            B[6, r, j] = min(max(u, -E[r, E_LIMIT, j]), E[r, E_LIMIT, j])
        rk4_stage(0, h, t, B[:, r, :], V[r], E[r])


@njit(cache=True, parallel=True)
def _stage(i, h, t, B, A, E):
    for r in prange(B.shape[1]):
        rk4_stage(i, h, t, B[:, r, :], A[r], E[r])


@njit(cache=True)
def _log(j, A1, M, B, Q, V, out, logQ, logV, logT, logD, logL, status, W):
    """Row j of the logs: state and torque at the tick, the controller's out, f + d
    (not for runs that have diverged: their later rows are not reported)."""
    for r in range(Q.shape[0]):
        if status[r] >= 0:
            continue
        logQ[r, j] = Q[r]
        logV[r, j] = V[r]
        logT[r, j] = B[6, r]
        logD[r, j] = out[r]
        lumped_truth(A1[r], M[r], B[6, r], W, logL[r, j])  # NaN for a non-finite torque


@njit(cache=True)
def _advance(B, Q, V, status, k, max_velocity):
    """Take the finished step into (Q, V); a run that diverges is marked at its first bad
    tick and frozen at its last good state (its later ticks are not reported)."""
    for r in range(Q.shape[0]):
        if status[r] >= 0:
            continue
        if diverged(B[0, r], B[1, r], max_velocity) >= 0:
            status[r] = k
            continue
        for j in range(Q.shape[1]):
            Q[r, j] = B[0, r, j]
            V[r, j] = B[1, r, j]


def simulate_batch(
    arm: Arm,
    runs: Sequence[BatchRun],
    reference: Reference,
    duration: float,
    config: DobacConfig | None = None,
    plant: PlantConfig | None = None,
    threads: int | None = None,
    record_every: int = 1,
    max_velocity: float = 1e3,
    progress: Callable[[int, int], None] | None = None,
) -> list[SimulationResult]:
    """Advance the runs together; one result per run, in order.

    ``record_every`` keeps every k-th tick in the results (metrics are then taken over
    those ticks); a run whose state goes non-finite or beyond ``max_velocity`` is cut at
    that tick and carries ``meta["error"]``.
    """
    if not runs:
        raise ConfigError("runs", runs, "needs at least one run")
    if arm.nq != arm.nv:
        raise ConfigError("arm", arm.name, "batched rollouts need revolute/prismatic joints only")
    if not (isinstance(record_every, int) and record_every >= 1):
        raise ConfigError("record_every", record_every, "must be a positive integer")
    config = config or DobacConfig()
    plant = plant or PlantConfig()
    R, nv = len(runs), arm.nv
    ctrls: list[DobacController] = []
    plants: list[Plant] = []
    for run in runs:
        cfg = run.config or config
        p = Plant(arm, run.plant or plant)
        c = make_controller(run.controller, arm, cfg, reference, duration, plant=p)
        if not isinstance(c, DobacController):
            raise ConfigError("controller", run.controller, "batches run controller1/2 only")
        if p.config.integrator != "rk4" or p.config.substeps != 1:
            raise ConfigError("plant", p.config, "batches integrate with RK4, one step per tick")
        ctrls.append(c)
        plants.append(p)
    dt = ctrls[0].dt
    if any(c.dt != dt for c in ctrls):
        raise ConfigError("dt", [c.dt for c in ctrls], "every run of a batch needs the same dt")
    shapes = {(c._P.shape, c._X.shape, c.actor.Wa.shape) for c in ctrls}
    if len(shapes) != 1:
        raise ConfigError("rbf", shapes, "every run of a batch needs the same RBF sizes")
    if not (math.isfinite(duration) and duration >= dt):
        raise ConfigError("duration", duration, f"must be finite and >= dt ({dt} s)")
    n = int(round(duration / dt))
    t_all = np.arange(n) * dt
    S, SD, SDD = (np.ascontiguousarray(x, dtype=float).reshape(n, nv)
                  for x in reference_table(reference, t_all))  # fmt: skip

    # Initial states and controller resets, exactly as single runs do them.
    Q = np.empty((R, nv))
    V = np.empty((R, nv))
    for r, (run, c) in enumerate(zip(runs, ctrls, strict=True)):
        Q[r] = arm.configuration(S[0]) if run.q0 is None else run.q0
        V[r] = SD[0] if run.v0 is None else run.v0
        c.reset(0.0, Q[r].copy(), V[r].copy())
    P = np.stack([c._P for c in ctrls])
    X = np.stack([c._X for c in ctrls])  # every run's state (see controllers.unpack_state)
    c0 = ctrls[0]
    o = state_out(c0.actor.rbf.n_nodes, c0.critic.rbf.n_nodes, nv)
    out = X[:, o : o + c0.out.shape[0]]  # each run's out, a view of its state
    E = np.stack([p.E for p in plants])
    # Groups of runs sharing a true model (payloads), one ModelPool each.
    threads = threads or os.cpu_count() or 1
    groups: dict[tuple, list[int]] = {}
    for r, p in enumerate(plants):
        groups.setdefault(tuple(p.config.payloads), []).append(r)
    pools = [
        (pin.ModelPool(plants[idx[0]].model, threads), np.array(idx)) for idx in groups.values()
    ]
    single = len(pools) == 1

    B = np.zeros((8, R, nv))
    A = np.zeros((R, nv))
    A1 = np.zeros((R, nv))
    M = np.empty((R, nv, nv))
    W = np.empty((nv + 1, nv))  # scratch of lumped_truth
    m_rec = (n + record_every - 1) // record_every
    logQ, logV, logT, logL = (np.empty((R, m_rec, nv)) for _ in range(4))
    logD = np.empty((R, m_rec, out.shape[1]))
    status = np.full(R, -1)
    model, data = arm.model, arm.data

    def aba_all(dest):
        if single:
            pin.abaInParallel(threads, pools[0][0], B[2].T, B[3].T, B[7].T, dest.T)
            return
        for pool, idx in pools:
            a = pin.abaInParallel(threads, pool, B[2][idx].T.copy(order="F"),
                                  B[3][idx].T.copy(order="F"), B[7][idx].T.copy(order="F"))  # fmt: skip
            dest[idx] = a.T

    every = max(1, n // 100)
    for k in range(n):
        t = k * dt
        for r in range(R):
            M[r] = pin.crba(model, data, Q[r])
        _controllers(P, X, Q, V, S[k], SD[k], SDD[k], M)
        _start(dt, t, B, Q, V, out, E, nv)
        aba_all(A1)
        for i in (1, 2, 3):
            _stage(i, dt, t, B, A1 if i == 1 else A, E)
            aba_all(A)
        if k % record_every == 0:
            _log(k // record_every, A1, M, B, Q, V, out, logQ, logV, logT, logD, logL, status, W)
        _stage(4, dt, t, B, A, E)
        _advance(B, Q, V, status, k, max_velocity)
        if progress is not None and (k % every == 0 or k == n - 1):
            progress(k + 1, n)

    results = []
    ticks = t_all[::record_every]
    for r, c in enumerate(ctrls):
        keep = m_rec if status[r] < 0 else status[r] // record_every + 1
        d = logD[r, :keep]
        f_hat, xi_hat = d[:, 2 * nv : 3 * nv], d[:, 3 * nv : 4 * nv]
        s_ref = S[::record_every][:keep]
        res = SimulationResult(
            t=ticks[:keep].copy(), q=logQ[r, :keep].copy(), v=logV[r, :keep].copy(),
            tau=logT[r, :keep].copy(), q_ref=arm.q_home + s_ref, s_ref=s_ref.copy(),
            v_ref=SD[::record_every][:keep].copy(), a_ref=SDD[::record_every][:keep].copy(),
            e=d[:, 4 * nv : 5 * nv].copy(), lumped_true=logL[r, :keep].copy(),
            lumped_hat=f_hat + xi_hat, f_hat=f_hat.copy(), xi_hat=xi_hat.copy(),
            value=d[:, 5 * nv].copy(), wa_norm=d[:, 5 * nv + 1].copy(),
            wc_norm=d[:, 5 * nv + 2].copy(),
            saturated=np.any(logT[r, :keep] != d[:, nv : 2 * nv], axis=1),
            controller=c.name, robot=arm.name, dt=dt * record_every,
            joint_names=tuple(arm.joint_names),
            meta={"duration": duration, "batch_index": r, "record_every": record_every,
                  "control_dt": dt},
        )  # fmt: skip
        if status[r] >= 0:
            res.meta["error"] = f"diverged at t = {(status[r] + 1) * dt:.4f} s"
        results.append(res)
    return results
