"""Batched rollouts: N independent closed loops advanced together, through the one loop.

The runs share the arm's nominal model, the reference, the control period and the
duration, and one controller kind (the same kernel and array sizes); they may differ in
gains and open choices, in the plant's friction, disturbance and payloads, and in the
initial state. Each tick, every controller runs its compiled kernel (in parallel over
the runs), and the plants advance with one ``pin.abaInParallel`` call per RK4 stage for
each group of runs sharing a true model (a ``pin.ModelPool`` each). Each run comes back
as the same :class:`SimulationResult` a single run gives, equal to it to rounding (ABA
in parallel and one call at a time agree to ~1e-14); a run that diverges is cut at that
tick and carries its ``divergence``, as a single run does.

Batches read the true state and apply the command: a sensor model
(:mod:`dobac_pin.plant.sensors`) and a controller whose nominal arm is not the plants'
(a model error, :mod:`dobac_pin.model.perturb`) are refused (ConfigError); such runs go
one by one through :func:`dobac_pin.sim.simulate`.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numba import njit, prange

from ..control.base import TrackingController
from ..control.registry import controller_step, kernel_code
from ..exceptions import ConfigError
from ..plant.pinocchio_plant import Plant
from ..plant.rk4 import rk4_begin, rk4_stage
from ..plant.sensors import SensorConfig
from ..reference.base import Reference, sample_table
from ._kernels import diverged, log_row
from .checks import check_run, check_run_size, divergence_error, initial_state
from .loop import Progress, run_loop
from .result import SimulationResult, build_result, log_width
from .tick import Parts, assemble


@njit(cache=True, parallel=True)
def _steps(code, P, X, Q, V, s, s_dot, s_ddot, M, status):
    """Every running run's controller step (a diverged run's controller is left as its
    last step left it, as a single run's is)."""
    for r in prange(P.shape[0]):
        if status[r] < 0:
            controller_step(code, P[r], X[r], Q[r], V[r], s, s_dot, s_ddot, M[r])


@njit(cache=True, parallel=True)
def _start(h, t, B, Q, V, X, E):
    """Load each run's state and its torque (saturated); prepare RK4 stage 0."""
    nv = Q.shape[1]
    for r in prange(B.shape[1]):
        for j in range(nv):
            B[0, r, j] = Q[r, j]
            B[1, r, j] = V[r, j]
        rk4_begin(h, t, B[:, r, :], X[r, :nv], E[r])


@njit(cache=True, parallel=True)
def _stage(i, h, t, B, A, E):
    for r in prange(B.shape[1]):
        rk4_stage(i, h, t, B[:, r, :], A[r], E[r])


@njit(cache=True)
def _log(j, A1, M, B, Q, V, X, LOG, status, W):
    """Row j of each running run's log: state, applied torque, out, the true f + d."""
    n_out = LOG.shape[2] - 4 * Q.shape[1]
    for r in range(Q.shape[0]):
        if status[r] < 0:
            log_row(LOG[r, j], Q[r], V[r], B[6, r], X[r, :n_out], A1[r], M[r], W)


@njit(cache=True)
def _advance(B, Q, V, status, failed, k, max_velocity):
    """Take the finished step into (Q, V); a run that diverges is marked at its first bad
    tick, its bad state kept in ``failed`` and the run frozen at its last good state.
    Returns how many runs are still going."""
    running = 0
    for r in range(Q.shape[0]):
        if status[r] >= 0:
            continue
        if diverged(B[0, r], B[1, r], max_velocity) >= 0:
            status[r] = k
            for i in range(Q.shape[1]):
                failed[r, 0, i] = B[0, r, i]
                failed[r, 1, i] = B[1, r, i]
            continue
        running += 1
        for i in range(Q.shape[1]):
            Q[r, i] = B[0, r, i]
            V[r, i] = B[1, r, i]
    return running


def simulate_batch(
    plants: Sequence[Plant],
    controllers: Sequence[TrackingController],
    reference: Reference,
    duration: float,
    q0: Sequence[np.ndarray | None] | None = None,
    v0: Sequence[np.ndarray | None] | None = None,
    threads: int | None = None,
    record_every: int = 1,
    max_velocity: float = 1e3,
    progress: Progress | None = None,
    sensor: SensorConfig | None = None,
) -> list[SimulationResult]:
    """Advance the runs ``(plants[r], controllers[r])`` together; one result per run, in
    order (see the module's docstring for what the runs must share). ``sensor`` must be
    None: batches run no sensor model (it is taken so that asking for one is refused
    with a ConfigError that says so, as :func:`~dobac_pin.sim.simulate` takes it).

    Args:
        plants: The true plants, one per run (Pinocchio plants of the controllers' arm).
        controllers: The controllers, one per run: one kind and size, one arm and dt.
        reference: The target every run tracks.
        duration: The simulated time [s].
        q0: Each run's initial configuration, or None (on the reference).
        v0: Each run's initial velocity, or None.
        threads: Threads of the parallel ABA and kernels (None: one per core).
        record_every: Keep every k-th tick in the results.
        max_velocity: The speed beyond which a run has diverged [rad/s or m/s].
        progress: ``progress(done, total)``, every 1 % of the ticks.
        sensor: Must be None.

    Returns:
        One :class:`~dobac_pin.sim.SimulationResult` per run, in order; a diverged run's
        ends at its divergence, its ``divergence`` set.

    Raises:
        ConfigError: runs that cannot share a batch (another arm, kind, dt, a sensor,
            a plant that is not integrated by RK4 in one step per tick).
    """
    if sensor is not None:
        raise ConfigError(
            "sensor",
            sensor,
            "batched rollouts read the true state: run sensed "
            "runs one at a time (simulate(..., sensor=...), or run())",
        )
    R = len(controllers)
    if R == 0 or len(plants) != R:
        raise ConfigError("runs", (len(plants), R), "needs as many plants as controllers (>= 1)")
    c0 = controllers[0]
    arm, dt, code = c0.arm, c0.dt, kernel_code(c0)
    if not arm.vector_space:
        raise ConfigError("arm", arm.name, "batched rollouts need revolute/prismatic joints only")
    if code is None:
        raise ConfigError("controller", c0.name, "has no kernel in the registry's dispatch")
    for c, p in zip(controllers, plants, strict=True):
        if c.arm is not arm:
            raise ConfigError("controllers", c.name, "every run of a batch needs the same arm")
        if kernel_code(c) != code or c.P.shape != c0.P.shape or c.X.shape != c0.X.shape:
            raise ConfigError(
                "controllers", c.name, "every run of a batch needs one controller kind and RBF size"
            )
        if c.dt != dt:
            raise ConfigError("dt", c.dt, f"every run of a batch needs the same dt ({dt})")
        if type(c).schedule is not TrackingController.schedule:
            raise ConfigError(
                "controllers", c.name, "adds a table of its own (ILC): run it with simulate"
            )
        c.check_plant(p)
        if p.arm is not arm:
            raise ConfigError(
                "plant",
                p.arm.name,
                "is not of the controllers' arm (a "
                "controller on a nominal copy, as a model error makes?): "
                "batched rollouts run the controllers on the plants' own arm; "
                "run these one at a time (simulate, or run())",
            )
        if not p.stepper(dt).fused:
            raise ConfigError(
                "plant",
                p.config,
                "batches integrate the arm with RK4, one step per tick, "
                "the disturbance in the config",
            )
    check_run(arm, reference, max_velocity)
    n, rows = check_run_size(
        f"a batch of {R} runs", duration, dt, record_every, arm.nq, arm.nv, c0.out.shape[0], runs=R
    )
    every, nv = record_every, arm.nv
    t_all = np.arange(n) * dt
    S, SD, SDD = (np.ascontiguousarray(x) for x in sample_table(reference, t_all))

    # Initial states and controller resets, exactly as single runs do them.
    starts = []
    for name, given in (("q0", q0), ("v0", v0)):
        given = [None] * R if given is None else list(given)
        if len(given) != R:
            raise ConfigError(name, len(given), f"needs one start (or None) per run: {R}")
        starts.append(given)
    Q, V = np.empty((R, nv)), np.empty((R, nv))
    for r, c in enumerate(controllers):
        Q[r], V[r] = initial_state(arm, S[0], SD[0], starts[0][r], starts[1][r])
        c.reset(0.0, Q[r].copy(), V[r].copy())
    P = np.stack([c.P for c in controllers])
    X = np.stack([c.X for c in controllers])  # every run's state (out at the start of each)
    E = np.stack([p.E for p in plants])
    # A controller's model terms (its "terms" state field) go into its row of X.
    terms = c0.state_slice("terms") if c0.terms_rows else None
    threads = threads or os.cpu_count() or 1
    groups: dict[tuple, list[int]] = {}
    for r, p in enumerate(plants):
        groups.setdefault(tuple(p.config.payloads), []).append(r)
    pools = [
        (pin.ModelPool(plants[idx[0]].model, threads), np.array(idx)) for idx in groups.values()
    ]
    single = len(pools) == 1
    B = np.zeros((8, R, nv))
    A, A1 = np.zeros((R, nv)), np.zeros((R, nv))
    M = np.empty((R, nv, nv))
    W = np.empty((nv + 1, nv))  # scratch of lumped_truth
    LOG = np.empty((R, rows, log_width(nv, nv, c0.out.shape[0])))
    status = np.full(R, -1)  # the tick at which each run diverged, or -1
    failed = np.zeros((R, 2, nv))  # each diverged run's (q, v) when it failed the check
    model, data = arm.model, arm.data

    def aba_all(dest):
        if single:
            pin.abaInParallel(threads, pools[0][0], B[2].T, B[3].T, B[7].T, dest.T)
            return
        for pool, idx in pools:
            a = pin.abaInParallel(
                threads,
                pool,
                B[2][idx].T.copy(order="F"),
                B[3][idx].T.copy(order="F"),
                B[7][idx].T.copy(order="F"),
            )
            dest[idx] = np.asarray(a).reshape(nv, len(idx)).T  # (a 1-D array when nv = 1)

    def act(k: int, t: float) -> np.ndarray:
        for r in range(R):
            M[r] = pin.crba(model, data, Q[r])
            if terms is not None:
                X[r, terms] = controllers[r].model_terms(t, Q[r], V[r]).ravel()
        _steps(code, P, X, Q, V, S[k], SD[k], SDD[k], M, status)
        _start(dt, t, B, Q, V, X, E)
        return M

    def integrate(k: int, t: float) -> np.ndarray:
        aba_all(A1)
        for i in (1, 2, 3):
            _stage(i, dt, t, B, A1 if i == 1 else A, E)
            aba_all(A)
        return A1

    def log(k: int, a1: np.ndarray, M: np.ndarray) -> int:
        if k % every == 0:
            _log(k // every, a1, M, B, Q, V, X, LOG, status, W)
        _stage(4, dt, 0.0, B, A, E)  # the last step reads no time
        running = _advance(B, Q, V, status, failed, k, max_velocity)
        return -1 if running else 0  # stop when every run has diverged

    tick, _ = assemble(Parts(act, integrate, log), dt)
    run_loop(n, dt, tick, progress)
    for r, c in enumerate(controllers):  # each controller's state as its own run leaves it
        c.X[:] = X[r]
    results = []
    meta = {"duration": duration, "record_every": every, "control_dt": dt}
    ref = (S[::every], SD[::every], SDD[::every])
    for r, c in enumerate(controllers):
        divergence = None
        keep = rows
        meta["ticks"] = n if status[r] < 0 else int(status[r]) + 1
        if status[r] >= 0:
            keep = status[r] // every + 1
            divergence = divergence_error(
                arm, *failed[r], max_velocity, (status[r] + 1) * dt
            ).record()
        results.append(
            build_result(
                arm,
                c.name,
                t_all[::every][:keep],
                ref,
                LOG[r, :keep],
                dt * every,
                {**meta, "batch_index": r},
                divergence,
            )
        )
    return results
