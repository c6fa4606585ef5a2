"""One tick of the closed loop, assembled from its parts: measure, act, integrate, log.

Every run drives the same tick (:func:`assemble`), built from four parts:

- **measure** ``(k)``: the sensors read the true state into what the controller reads,
  (q_m, v_m) (:func:`measure_part`); without a sensor model it is None and q_m, v_m
  *are* the true state's arrays, so the tick does nothing for it;
- **act** ``(k, t) -> M``: the nominal mass matrix at the measured q (``pin.crba``), the
  controller's model terms and its kernel, the drives' torque (the command, or its lag);
  returns M, the tick's nominal mass matrix;
- **integrate** ``(k, t) -> a``: the plant over one control period under the applied
  torque; returns what the log part needs of the accelerations;
- **log** ``(k, a, M) -> int``: the tick's row of the log (when it is a recorded one)
  and the divergence check of the new state: -1, or >= 0 to stop.

and, with a sensor model, a **truth** part ``(k, M) -> M``: the nominal mass matrix at
the *true* q (a second ``pin.crba``) on the recorded ticks, for the logged
f + d = v' - M(q)^-1 tau (without one the controller's M is at the true q already).

Two kinds of integrate/log parts exist: the plant's own stepper (:func:`stepper_parts`,
any plant) and its RK4 stages driven here in compiled code around Pinocchio's four ABA
calls (:func:`fused_parts`, where the stepper allows it: ``stepper.fused``), which give
the same numbers, digit for digit. In the fused parts the act part's compiled call also
prepares RK4's stage 0, and the log part's finishes the step (five compiled calls a
tick with few arguments each: numba's per-call cost is most of a 2-DOF tick). The fused
parts also carry the same ticks in compiled code (``Parts.native``, :mod:`.native`: a
loop in C++ calling Pinocchio and these compiled parts, no Python between them), which
:func:`~dobac_pin.sim.loop.run_loop` runs in their place where it can. A batch
(:mod:`dobac_pin.sim.batch`) brings its own parts, over all its runs at once.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..plant.rk4 import rk4_stage
from ..plant.sensors import SensorModel, actuate, sense
from ._kernels import SENSED_TICK_STARTS, TICK_STARTS, log_tick, tick_end
from .native import CompiledLoop, compiled_loop

Monitor = Callable[[float, np.ndarray], None]


@dataclass
class Parts:
    """The parts of a tick (see the module's docstring); ``measure`` and ``truth`` are
    None when there is no sensor model."""

    act: Callable[[int, float], np.ndarray]
    integrate: Callable[[int, float], object]
    log: Callable[[int, object, np.ndarray], int]
    measure: Callable[[int], None] | None = None
    truth: Callable[[int, np.ndarray], np.ndarray] | None = None
    measured: tuple[np.ndarray, np.ndarray] | None = None  # where measure leaves (q_m, v_m)
    native: CompiledLoop | None = None  # the same ticks in the compiled loop, where it runs


def assemble(
    parts: Parts, dt: float, q: np.ndarray | None = None, monitor: Monitor | None = None
) -> tuple[Callable[[int, float], int], list]:
    """The tick :func:`~dobac_pin.sim.loop.run_loop` drives, ``tick(k, t) -> int``, and a
    one-slot list holding the last tick's nominal M (what the run leaves in
    ``controller.M``). ``monitor(t + dt, q)`` is called after every tick (a live
    viewer; ``q`` the true configuration the integrate part advances in place)."""
    measure, act, truth, integrate, log = (
        parts.measure,
        parts.act,
        parts.truth,
        parts.integrate,
        parts.log,
    )
    last = [None]

    def tick(k: int, t: float) -> int:
        if measure is not None:
            measure(k)
        M = last[0] = act(k, t)
        a = integrate(k, t)
        bad = log(k, a, M if truth is None else truth(k, M))
        if monitor is not None:
            monitor(t + dt, q)
        return bad

    def bare_tick(k: int, t: float) -> int:  # the same tick without the absent parts
        M = last[0] = act(k, t)
        return log(k, integrate(k, t), M)

    if measure is None and truth is None and monitor is None:
        return bare_tick, last
    return tick, last


def measure_part(arm, sensing: SensorModel | None, q: np.ndarray, v: np.ndarray):
    """``(measure, q_m, v_m)``: the measure part on the true state (q, v) (arrays the
    plant advances in place) and the arrays it leaves the measurement in. No sensor
    model: ``(None, q, v)``. The sensors read joint coordinates: q itself on an arm of
    revolute and prismatic joints, else its absolute joint coordinates (a continuous
    joint's angle), from which the measured configuration is rebuilt (``pin.integrate``
    from the neutral one)."""
    if sensing is None:
        return None, q, v
    SP, SX = sensing.P, sensing.X
    if arm.vector_space:

        def measure(k: int) -> None:
            sense(SP, SX, k, q, v)

        return measure, sensing.q, sensing.v
    model, neutral, y_m = arm.model, pin.neutral(arm.model), sensing.q
    q_m = np.empty(arm.nq)

    def measure_angles(k: int) -> None:
        sense(SP, SX, k, arm.angles(q), v)
        q_m[:] = pin.integrate(model, neutral, y_m)

    return measure_angles, q_m, sensing.v


def truth_part(controller, q: np.ndarray, every: int):
    """The truth part of a sensed run: the nominal M at the true q on recorded ticks
    (``q``: the array that holds the tick's start state when the log part runs)."""
    model, truth, crba = controller.model, controller.model.createData(), pin.crba

    def true_M(k: int, M: np.ndarray) -> np.ndarray:
        return crba(model, truth, q) if k % every == 0 else M

    return true_M


def fused_parts(controller, stepper, code, reference, LOG, every, max_velocity, sensing):
    """The parts of a tick on a plant whose RK4 stages run here (``stepper.fused``, a
    controller in the registry's dispatch ``code``): crba, the controller's kernel with
    stage 0 (through the sensors and the drives' lag with a sensor model), then ABA and
    a stage three times, ABA and the last stage with the log."""
    REF = np.ascontiguousarray(np.stack(reference, axis=1))  # (n, 3, nv): s, s', s'' by tick
    P, X, out = controller.P, controller.X, controller.out
    model, data, crba, aba = controller.model, controller.data, pin.crba, pin.aba
    terms = controller.model_terms if controller.terms_rows else None
    B, E, h = stepper.B, stepper.E, stepper.h
    pm, pdata = stepper.model, stepper.data
    q, v, qs, vs, tau_eff = B[0], B[1], B[2], B[3], B[7]
    W = np.empty((B.shape[1] + 1, B.shape[1]))  # scratch of the truth's solve
    measure, q_m, v_m = measure_part(controller.arm, sensing, q, v)

    if sensing is None:
        tick_start = TICK_STARTS[code]  # compiled for this controller's kernel alone

        def act(k: int, t: float) -> np.ndarray:
            M = crba(model, data, q)
            if terms is not None:
                terms(t, q, v)  # into the controller's state
            tick_start(k, t, P, X, REF, M, B, E)
            return M

    else:
        SP, SX = sensing.P, sensing.X
        sensed_tick_start = SENSED_TICK_STARTS[code]

        def act(k: int, t: float) -> np.ndarray:
            M = crba(model, data, q_m)
            if terms is not None:
                terms(t, q_m, v_m)  # into the controller's state
            sensed_tick_start(k, t, P, X, REF, M, B, E, SP, SX)
            return M

    def integrate(k: int, t: float) -> tuple[np.ndarray, np.ndarray]:
        a1 = aba(pm, pdata, qs, vs, tau_eff)
        rk4_stage(1, h, t, B, a1, E)
        a = aba(pm, pdata, qs, vs, tau_eff)
        rk4_stage(2, h, t, B, a, E)
        a = aba(pm, pdata, qs, vs, tau_eff)
        rk4_stage(3, h, t, B, a, E)
        return a1, aba(pm, pdata, qs, vs, tau_eff)

    def log(k: int, a: tuple, M: np.ndarray) -> int:
        return tick_end(k, h, B, a[1], a[0], M, LOG, out, W, max_velocity, every)

    truth = None if sensing is None else truth_part(controller, q, every)
    native = compiled_loop(controller, stepper, code, REF, LOG, W, every, max_velocity, sensing)
    return Parts(act, integrate, log, measure, truth, (q_m, v_m), native)


def stepper_parts(controller, stepper, reference, LOG, every, max_velocity, sensing):
    """The parts of a tick on any plant (an arm whose configuration space is not R^n,
    several substeps, Euler, a Python tau_d(t), a plant of one's own): the controller's
    kernel (on joint coordinates about home and a shifted reference where the
    configuration space is not R^n), then the plant's stepper."""
    S, SD, SDD = reference
    kernel, P, X, out = controller.kernel, controller.P, controller.X, controller.out
    model, data, crba = controller.model, controller.data, pin.crba
    terms = controller.model_terms if controller.terms_rows else None
    q, v, tau = stepper.q, stepper.v, stepper.tau
    vector_space, shifted = controller.vector_space, controller.shifted_reference
    u = out[: controller.nv]
    W = np.empty((controller.nv + 1, controller.nv))
    q0, v0 = np.empty_like(q), np.empty_like(v)  # the tick's start state, for its row
    advance = stepper.advance
    measure, q_m, v_m = measure_part(controller.arm, sensing, q, v)
    SP, SX = (None, None) if sensing is None else (sensing.P, sensing.X)

    def act(k: int, t: float) -> np.ndarray:
        M = crba(model, data, q_m)
        if terms is not None:
            terms(t, q_m, v_m)  # into the controller's state
        if vector_space:
            kernel(P, X, q_m, v_m, S[k], SD[k], SDD[k], M)
        else:
            coords, s = shifted(q_m, S[k])
            kernel(P, X, coords, v_m, s, SD[k], SDD[k], M)
        return M

    def integrate(k: int, t: float) -> np.ndarray:
        if k % every == 0:
            q0[:], v0[:] = q, v
        return advance(t, u if SP is None else actuate(SP, SX, k, u))

    def log(k: int, a0: np.ndarray, M: np.ndarray) -> int:
        record = k % every == 0
        return log_tick(LOG[k // every], q0, v0, tau, out, a0, M, W, q, v, max_velocity, record)

    truth = None if sensing is None else truth_part(controller, q0, every)  # the start state
    return Parts(act, integrate, log, measure, truth, (q_m, v_m))
