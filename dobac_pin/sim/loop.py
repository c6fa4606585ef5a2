"""The closed loop: the one place where the controller and the plant meet.

At each tick t[k] = k dt the controller's compiled step reads the measured (q, v), the
reference and its nominal mass matrix and leaves a torque in its ``out``; the plant holds
that torque over [t[k], t[k+1]) and integrates. The loop logs the ground truth of the
lumped term, f + d = v' - g tau with g = M^-1 of the controller's nominal model, which
the controller never sees. :func:`run_loop` is the loop itself; a single run
(:func:`simulate`) and a batch (:func:`dobac_pin.sim.batch.simulate_batch`) are the two
kinds of tick it drives.

Without a sensor model the measured state is the true one and the plant gets the
command. With one (:class:`dobac_pin.plant.sensors.SensorConfig`), the controller (its
``M(q_m)``, its model terms, its kernel) reads the sensors' (q_m, v_m) and the plant
gets the drives' lagged torque; the log keeps the true state, the torque applied and
f + d = v' - M_nom(q)^-1 tau at the true q (a second ``pin.crba`` on the nominal model,
on the recorded ticks).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from .._validation import check_allocation, check_count, memory_budget
from ..control.base import TrackingController
from ..control.layout import OutLayout
from ..control.registry import kernel_code
from ..exceptions import ConfigError, DivergenceError
from ..plant.rk4 import rk4_stage
from ..plant.sensors import SensorConfig, SensorModel, sense
from ..plant.unknowns import E_LIMIT
from ..reference.base import Reference, ReferenceSample, sample_table
from ._kernels import diverged, log_tick, sensed_tick_start, tick_end, tick_start
from .result import SimulationResult, build_result, log_layout, log_width

Progress = Callable[[int, int], None]


def divergence_error(
    arm, q: np.ndarray, v: np.ndarray, max_velocity: float, time: float
) -> DivergenceError:
    """The error of a run whose state (q, v) left the admissible region at ``time``: what
    went bad, as the loop's check saw it (a velocity, else an entry of q)."""
    bad = diverged(q, v, max_velocity)
    if bad < arm.nv:
        return DivergenceError(float(time), arm.joint_names[bad], "velocity", float(v[bad]))
    i = bad - arm.nv
    model = arm.model
    jid = next(
        j
        for j in range(1, model.njoints)
        if model.joints[j].idx_q <= i < model.joints[j].idx_q + model.joints[j].nq
    )
    return DivergenceError(float(time), model.names[jid], "configuration", float(q[i]))


def run_loop(
    n: int,
    dt: float,
    tick: Callable[[int, float], int],
    progress: Progress | None = None,
    first: int = 0,
) -> int:
    """Run ``tick(k, (first + k) dt)`` for k = 0 .. n - 1 (``first``: the absolute tick the
    run starts at); a tick returns -1, or >= 0 when the run must stop there (a
    divergence). Returns the index of the tick that stopped it, or -1."""
    every = max(1, n // 100)
    for k in range(n):
        if tick(k, (first + k) * dt) >= 0:
            return k
        if progress is not None and (k % every == 0 or k == n - 1):
            progress(k + 1, n)
    return -1


def ticks(duration: float, dt: float, record_every: int = 1) -> tuple[int, int]:
    """The number of control ticks of a run and of the rows it records."""
    if not (isinstance(duration, int | float) and math.isfinite(duration) and duration > 0):
        raise ConfigError("duration", duration, "must be finite and > 0 [s]")
    if duration < dt:
        raise ConfigError("duration", duration, f"is shorter than one control period ({dt} s)")
    every = check_count("record_every", record_every)
    n = int(round(duration / dt))
    return n, (n + every - 1) // every


def run_bytes(
    n: int, rows: int, nq: int, nv: int, n_out: int, runs: int = 1, kept: int = 1
) -> float:
    """The memory [bytes] a run (or a batch of ``runs``) allocates for ``n`` ticks of
    which ``rows`` are recorded: the time and reference tables (t, s, s', s'' per tick and
    the compiled tick's copy of the last three), each run's log of ``rows`` x
    :func:`log_width` floats, and the results built from the logs (the same columns, the
    reference's), ``kept`` of them held at once per run (a float: it may exceed int64)."""
    width = log_width(nq, nv, n_out)
    tables = 8.0 * n * (1 + 6 * nv)
    logs = 8.0 * runs * rows * width
    results = 8.0 * runs * kept * rows * (width + nq + 3 * nv + 4)
    return tables + logs + results


def check_run_size(
    what: str,
    duration: float,
    dt: float,
    record_every: int,
    nq: int,
    nv: int,
    n_out: int,
    runs: int = 1,
    kept: int = 1,
    extra: float = 0.0,
) -> tuple[int, int]:
    """The run's (ticks, recorded rows), after refusing (:func:`check_allocation`) a run
    whose tables, logs and results (:func:`run_bytes`) and ``extra`` bytes (its
    controllers) exceed the memory budget, with the way under it: the largest
    ``record_every`` (as the TOML, RunSpec or simulate() setting that thins the run in
    memory), duration or dt that fits."""
    n, rows = ticks(duration, dt, record_every)
    total = run_bytes(n, rows, nq, nv, n_out, runs, kept) + extra
    budget = memory_budget()
    if total <= budget:
        return n, rows
    per_tick = run_bytes(1, 0, nq, nv, n_out, runs, kept)  # the tables: every tick
    per_row = run_bytes(0, 1, nq, nv, n_out, runs, kept)  # the log and the results
    room = budget - extra
    fits = int(room / (per_tick + per_row / record_every)) if room > 0 else 0
    remedies = []
    if room > per_tick * n:  # the tables fit: keep fewer rows
        every = math.ceil(per_row * n / (room - per_tick * n))
        remedies.append(
            f"keep every k-th tick in memory, k >= {every}: [simulation] record_every = "
            f"{every} in the TOML file (RunSpec.record_every, simulate(record_every={every}) "
            "in Python), the metrics then being over the kept ticks (the command line's "
            "--record-every thins the saved files only)"
        )
    if fits >= 1:
        remedies.append(f"a shorter run (duration <= {fits * dt:.4g} s at dt = {dt:g} s)")
        remedies.append(f"a larger dt (>= {duration / fits:.3g} s for {duration:g} s)")
    else:
        remedies.append("fewer RBF nodes or fewer runs at once")
    check_allocation(
        f"{what}: {n:.4g} ticks of {dt:g} s, {rows:.4g} recorded rows",
        total,
        "; or ".join(remedies),
    )
    return n, rows


def check_run(arm, reference: Reference, max_velocity: float) -> None:
    """What every run checks before it starts, single or batched."""
    if not max_velocity > 0:
        raise ConfigError("max_velocity", max_velocity, "must be > 0")
    if reference.nv != arm.nv:
        raise ConfigError("reference", reference.nv, f"has {reference.nv} joints, the arm {arm.nv}")


KEEP = ("nothing", "learned", "all")  # what of the controller's state a run starts from


def start_tick(t0: float, dt: float) -> int:
    """The absolute tick a run starting at ``t0`` [s] starts at: t0 must be a whole number
    (>= 0) of control periods, so that its ticks fall on the times a run from 0 visits."""
    if not (isinstance(t0, int | float) and math.isfinite(t0) and t0 >= 0):
        raise ConfigError("t0", t0, "must be finite and >= 0 [s]")
    if t0 / dt > 2.0**53:  # beyond whole ticks a float counts exactly
        raise ConfigError("t0", t0, f"is beyond 2^53 control periods of {dt:g} s")
    k0 = int(round(t0 / dt))
    if abs(k0 * dt - t0) > 1e-6 * dt + 1e-12 * t0:
        raise ConfigError("t0", t0, f"is not a whole number of control periods (dt = {dt:g} s)")
    return k0


def initial_state(arm, S0, SD0, q0, v0) -> tuple[np.ndarray, np.ndarray]:
    """On the reference at t = 0 unless given."""
    q = arm.configuration(S0) if q0 is None else np.asarray(q0, dtype=float).copy()
    v = SD0.copy() if v0 is None else np.asarray(v0, dtype=float).copy()
    if q.shape != (arm.nq,) or v.shape != (arm.nv,):
        raise ConfigError(
            "q0, v0", (q.shape, v.shape), f"must have shapes ({arm.nq},), ({arm.nv},)"
        )
    return q, v


def simulate(
    plant,
    controller: TrackingController,
    reference: Reference,
    duration: float,
    q0: np.ndarray | None = None,
    v0: np.ndarray | None = None,
    max_velocity: float = 1e3,
    progress: Progress | None = None,
    record_every: int = 1,
    monitor: Callable[[float, np.ndarray], None] | None = None,
    on_divergence: str = "raise",
    fused: bool = True,
    sensor: SensorConfig | None = None,
    t0: float = 0.0,
    keep: str = "nothing",
) -> SimulationResult:
    """Run the closed loop for ``duration`` seconds at the controller's period.

    The run starts on the reference (q0 = q_ref(0), v0 = s_dot(0)) unless q0, v0 are
    given; ``record_every`` keeps every k-th tick in the result; ``monitor(t, q)`` is
    called after every tick with the new state (a live viewer). A run whose state goes
    non-finite or whose velocity exceeds ``max_velocity`` [rad/s or m/s] stops there:
    with ``on_divergence="raise"`` (default) as a :class:`DivergenceError` carrying the
    trajectory so far, with ``"return"`` as that result, its ``divergence`` set.

    ``fused``: drive the plant's RK4 stages in the loop's own compiled tick where the
    plant allows it (a Pinocchio plant on R^n, one RK4 step per tick); ``False`` forces
    the plant's stepper, which gives the same numbers, digit for digit, slower.

    ``t0`` [s] (a whole number of control periods): the run covers [t0, t0 + duration],
    the reference and the plant's disturbance read at absolute time (q0, v0 default to
    the reference at t0). ``keep``: what of the controller's state the run starts from:
    ``"nothing"`` (default: every state reset at (q0, v0)), ``"learned"`` (its learned
    weights kept, its observers and estimators restarted: another run of the task,
    :meth:`~dobac_pin.control.TrackingController.restart`), ``"all"`` (every state as it
    is: with t0, q0, v0 where a run stopped, its continuation, bit for bit).

    ``sensor``: the sensors and drives between plant and controller
    (:mod:`dobac_pin.plant.sensors`; None: the controller reads the true state and the
    plant gets its command). The result's ``meta["sensor"]`` records it.
    The sensors start afresh with every run (the velocity filter, the delay line, the
    actuator lag and the noise's tick counter): a continued run (``keep="all"``) is
    its continuation bit for bit only without a sensor.
    """
    arm = controller.arm
    dt = controller.dt
    check_run(arm, reference, max_velocity)
    if on_divergence not in ("raise", "return"):
        raise ConfigError("on_divergence", on_divergence, "must be 'raise' or 'return'")
    if controller.kernel is None:
        raise ConfigError("controller", type(controller).__name__, "has no compiled kernel")
    if plant.nq != arm.nq or plant.nv != arm.nv:
        raise ConfigError(
            "plant",
            (plant.nq, plant.nv),
            f"has (nq, nv) = ({plant.nq}, {plant.nv}), the controller's arm ({arm.nq}, {arm.nv})",
        )
    controller.check_plant(plant)
    sensing = None if sensor is None else SensorModel(sensor, arm, dt)
    if keep not in KEEP:
        raise ConfigError("keep", keep, f"must be one of {', '.join(KEEP)}")
    k0 = start_tick(t0, dt)
    n, rows = check_run_size(
        "the run", duration, dt, record_every, arm.nq, arm.nv, controller.out.shape[0]
    )
    every = record_every
    t_all = (k0 + np.arange(n)) * dt
    S, SD, SDD = sample_table(reference, t_all)
    q, v = initial_state(arm, S[0], SD[0], q0, v0)
    nq, nv = arm.nq, arm.nv
    out = controller.out
    LOG = np.empty((rows, log_width(nq, nv, out.shape[0])))
    if keep != "all":  # the controller starts from what it reads at the first tick
        q_r, v_r = (
            (q, v) if sensing is None else (m.copy() for m in measurer(arm, sensing)(0, q, v))
        )
        if keep == "nothing":
            controller.reset(t_all[0], q_r, v_r)
        else:
            controller.restart(t_all[0], q_r, v_r)
    stepper = plant.stepper(dt)
    stepper.load(q, v)
    q, v = stepper.q, stepper.v  # the state lives in the stepper
    code = kernel_code(controller)
    compiled = fused and code is not None and controller.vector_space and stepper.fused
    if sensing is not None:
        tick, last = _sensed_tick(
            controller,
            stepper,
            code if compiled else None,
            (S, SD, SDD),
            LOG,
            every,
            max_velocity,
            monitor,
            sensing,
        )
    elif compiled:
        tick, last = _fused_tick(
            controller, stepper, code, (S, SD, SDD), LOG, every, max_velocity, monitor
        )
    else:
        tick, last = _stepper_tick(
            controller, stepper, (S, SD, SDD), LOG, every, max_velocity, monitor
        )
    stop = run_loop(n, dt, tick, progress, first=k0)
    if last["M"] is not None:
        controller.M = last["M"]
    meta = {
        "duration": duration,
        "record_every": every,
        "control_dt": dt,
        "ticks": n if stop < 0 else stop + 1,
        **getattr(plant, "engine_meta", {}),
    }
    if sensor is not None:
        meta["sensor"] = sensor.record()
    if k0:
        meta["t0"] = float(t_all[0])
    kept = rows if stop < 0 else stop // every + 1
    recorded = (t_all[::every][:kept], (S[::every], SD[::every], SDD[::every]), LOG[:kept])
    if stop < 0:
        result = build_result(
            arm, controller.name, *recorded, dt * every, meta, sensed=sensing is not None
        )
        error = None
    else:  # the stepper's state is the one that failed the check
        error = divergence_error(arm, q, v, max_velocity, (k0 + stop + 1) * dt)
        result = build_result(
            arm,
            controller.name,
            *recorded,
            dt * every,
            meta,
            divergence=error.record(),
            sensed=sensing is not None,
        )
    if sensing is not None and sensing.beta < 1.0:
        result.saturated = clipped_under_lag(LOG[:kept], arm, stepper.E[E_LIMIT])
    if error is None:
        return result
    if on_divergence == "raise":
        error.result = result
        raise error
    return result


def _fused_tick(controller, stepper, code, reference, LOG, every, max_velocity, monitor):
    """A tick on a plant whose RK4 stages run here: crba, the controller's kernel with
    stage 0, then ABA and a stage three times, ABA and the last stage with the log: five
    compiled calls with few arguments each (numba's per-call cost is most of a 2-DOF tick)."""
    REF = np.ascontiguousarray(np.stack(reference, axis=1))  # (n, 3, nv): s, s', s'' by tick
    P, X, out = controller.P, controller.X, controller.out
    model, data, crba, aba = controller.model, controller.data, pin.crba, pin.aba
    terms = controller.model_terms if controller.terms_rows else None
    B, E, h = stepper.B, stepper.E, stepper.h
    pm, pdata = stepper.model, stepper.data
    q, v, qs, vs, tau_eff = B[0], B[1], B[2], B[3], B[7]
    W = np.empty((B.shape[1] + 1, B.shape[1]))  # scratch of the truth's solve
    last = {"M": None}

    def tick(k: int, t: float) -> int:
        M = crba(model, data, q)
        if terms is not None:
            terms(t, q, v)  # into the controller's state
        tick_start(code, k, t, P, X, REF, M, B, E)
        a1 = aba(pm, pdata, qs, vs, tau_eff)
        rk4_stage(1, h, t, B, a1, E)
        a = aba(pm, pdata, qs, vs, tau_eff)
        rk4_stage(2, h, t, B, a, E)
        a = aba(pm, pdata, qs, vs, tau_eff)
        rk4_stage(3, h, t, B, a, E)
        a = aba(pm, pdata, qs, vs, tau_eff)
        bad = tick_end(k, h, B, a, a1, M, LOG, out, W, max_velocity, every)
        if monitor is not None:
            monitor(t + h, q)
        last["M"] = M
        return bad

    return tick, last


def _stepper_tick(controller, stepper, reference, LOG, every, max_velocity, monitor):
    """A tick on any plant: the controller's kernel, then the plant's stepper (an arm
    whose configuration space is not R^n, several substeps, Euler, a Python tau_d(t))."""
    S, SD, SDD = reference
    kernel, P, X, out = controller.kernel, controller.P, controller.X, controller.out
    model, data, crba = controller.model, controller.data, pin.crba
    terms = controller.model_terms if controller.terms_rows else None
    q, v, tau = stepper.q, stepper.v, stepper.tau
    vector_space, shifted = controller.vector_space, controller.shifted_reference
    u = out[: controller.nv]
    W = np.empty((controller.nv + 1, controller.nv))
    q0, v0 = np.empty_like(q), np.empty_like(v)  # the tick's start state, for its row
    advance, dt = stepper.advance, controller.dt
    last = {"M": None}

    def tick(k: int, t: float) -> int:
        M = crba(model, data, q)
        if terms is not None:
            terms(t, q, v)  # into the controller's state
        if vector_space:
            kernel(P, X, q, v, S[k], SD[k], SDD[k], M)
        else:
            coords, s = shifted(q, S[k])
            kernel(P, X, coords, v, s, SD[k], SDD[k], M)
        record = k % every == 0
        if record:
            q0[:], v0[:] = q, v
        a0 = advance(t, u)
        bad = log_tick(LOG[k // every], q0, v0, tau, out, a0, M, W, q, v, max_velocity, record)
        if monitor is not None:
            monitor(t + dt, q)
        last["M"] = M
        return bad

    return tick, last


def clipped_under_lag(log: np.ndarray, arm, limit: np.ndarray) -> np.ndarray:
    """Per logged tick of a run whose drives lag the command, whether the torque was
    clipped: by the controller at its effort limits (its u differs from its u_demand) or
    by the plant's actuators (the applied torque at their limit). (Without a lag the
    applied torque differing from u_demand says it; with one it always differs.)"""
    out = OutLayout(arm.nv)
    cols = log_layout(arm.nq, arm.nv, out.size)
    parts = out.columns(log[:, cols["out"]])
    tau = log[:, cols["tau"]]
    return np.any(parts["u"] != parts["u_demand"], axis=1) | np.any(np.abs(tau) >= limit, axis=1)


def measurer(arm, sensing: SensorModel) -> Callable[[int, np.ndarray, np.ndarray], tuple]:
    """``measure(k, q, v)``: tick k's (q_m, v_m) of the true state (q, v). The sensors read
    the joint coordinates: q itself on an arm of revolute and prismatic joints, else the
    absolute joint coordinates (a continuous joint's angle), from which the measured
    configuration is rebuilt (``pin.integrate`` from the neutral one)."""
    if arm.vector_space:
        return sensing.measure
    model, neutral = arm.model, pin.neutral(arm.model)

    def measure(k: int, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        y, v_m = sensing.measure(k, arm.angles(q), v)
        return pin.integrate(model, neutral, y), v_m

    return measure


def _sensed_tick(controller, stepper, code, reference, LOG, every, max_velocity, monitor, sensing):
    """A tick through the sensor model: the sensors measure the true state, the
    controller runs on the measurement (its M at the measured q), the drives lag its
    command, the plant integrates, and the log keeps the true state, the applied torque
    and f + d with the nominal M at the true q. With a dispatch ``code`` (a Pinocchio
    plant on R^n, one RK4 step per tick) the measurement, the controller and the lag are
    compiled calls around the plant's own ABA calls (:func:`sense`,
    :func:`~dobac_pin.sim._kernels.sensed_tick_start`); otherwise the controller's
    ``compute`` and the plant's stepper, which give the same numbers."""
    model, data, crba, aba = controller.model, controller.data, pin.crba, pin.aba
    truth = model.createData()  # the nominal model at the true state, for the log's f + d
    out = controller.out
    W = np.empty((controller.nv + 1, controller.nv))  # scratch of the truth's solve
    q, v = stepper.q, stepper.v
    if code is None:
        tick = _sensed_stepper_tick(
            controller, stepper, reference, LOG, every, max_velocity, sensing, truth, W
        )
        return _watched(tick, monitor, controller.dt, q), {"M": None}
    REF = np.ascontiguousarray(np.stack(reference, axis=1))  # (n, 3, nv): s, s', s'' by tick
    P, X = controller.P, controller.X
    terms = controller.model_terms if controller.terms_rows else None
    SP, SX, q_m, v_m = sensing.P, sensing.X, sensing.q, sensing.v
    B, E, h = stepper.B, stepper.E, stepper.h
    pm, pdata = stepper.model, stepper.data
    qs, vs, tau_eff = B[2], B[3], B[7]

    def tick(k: int, t: float) -> int:
        sense(SP, SX, k, q, v)
        M = crba(model, data, q_m)
        if terms is not None:
            terms(t, q_m, v_m)  # into the controller's state
        sensed_tick_start(code, k, t, P, X, REF, M, B, E, SP, SX)
        a = a1 = aba(pm, pdata, qs, vs, tau_eff)
        for i in (1, 2, 3):
            rk4_stage(i, h, t, B, a, E)
            a = aba(pm, pdata, qs, vs, tau_eff)
        M_true = crba(model, truth, q) if k % every == 0 else M
        controller.M = M
        return tick_end(k, h, B, a, a1, M_true, LOG, out, W, max_velocity, every)

    return _watched(tick, monitor, h, q), {"M": None}


def _watched(tick, monitor, dt: float, q: np.ndarray):
    """``tick``, followed by ``monitor(t + dt, q)`` when there is a monitor."""
    if monitor is None:
        return tick

    def watched(k: int, t: float) -> int:
        bad = tick(k, t)
        monitor(t + dt, q)
        return bad

    return watched


def _sensed_stepper_tick(
    controller, stepper, reference, LOG, every, max_velocity, sensing, truth, W
):
    """The sensed tick on any plant (see :func:`_sensed_tick`): the controller's
    ``compute`` on the measurement (which keeps its M), the plant's stepper under the
    lagged torque."""
    S, SD, SDD = reference
    model, crba, compute = controller.model, pin.crba, controller.compute
    measure, actuate, advance = measurer(controller.arm, sensing), sensing.actuate, stepper.advance
    q, v, tau, out = stepper.q, stepper.v, stepper.tau, controller.out
    q0, v0 = np.empty_like(q), np.empty_like(v)  # the tick's start state, for its row

    def tick(k: int, t: float) -> int:
        q_m, v_m = measure(k, q, v)
        u = compute(t, q_m, v_m, ReferenceSample(S[k], SD[k], SDD[k]))
        record = k % every == 0
        if record:
            q0[:], v0[:] = q, v
        a0 = advance(t, actuate(k, u))
        M_true = crba(model, truth, q0) if record else controller.M
        return log_tick(
            LOG[k // every], q0, v0, tau, out, a0, M_true, W, q, v, max_velocity, record
        )

    return tick


def final_state(plant, result: SimulationResult) -> tuple[np.ndarray, np.ndarray]:
    """The plant's state (q, v) where a run ended, at ``result.start + result.duration``:
    one step of the plant from the run's last tick under the torque logged there, which is
    what the loop did (the same RK4, digit for digit). With the controller's state
    (:class:`~dobac_pin.control.state_file.ControllerState`), what continues the run:
    ``simulate(plant, controller, reference, T, t0=end, q0=q, v0=v, keep="all")``. The run
    must have recorded every tick and must not have diverged."""
    if result.diverged:
        raise ConfigError("result", result.controller, "diverged: its state is not a start")
    every = result.meta.get("record_every", 1) * result.saved_every
    if every != 1 or "control_dt" not in result.meta:
        raise ConfigError(
            "result",
            result.controller,
            "must hold every control tick "
            "(record_every = 1, saved whole) to give where its plant ended",
        )
    dt = float(result.meta["control_dt"])
    q, v, _ = plant.step(float(result.t[-1]), result.q[-1], result.v[-1], result.tau[-1], dt)
    return q, v
