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

from .controllers import TrackingController
from .exceptions import ConfigError, DivergenceError
from .plant import Plant
from .reference import Reference
from .result import SimulationResult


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
    n = int(round(duration / dt))
    nq, nv = arm.nq, arm.nv
    ref0 = reference.sample(0.0)
    q = arm.configuration(ref0.s) if q0 is None else np.asarray(q0, dtype=float).copy()
    v = ref0.s_dot.copy() if v0 is None else np.asarray(v0, dtype=float).copy()

    log = {
        "t": np.arange(n) * dt, "q": np.empty((n, nq)), "v": np.empty((n, nv)),
        "tau": np.empty((n, nv)), "q_ref": np.empty((n, nq)),
        "s_ref": np.empty((n, nv)), "v_ref": np.empty((n, nv)),
        "a_ref": np.empty((n, nv)), "e": np.empty((n, nv)), "lumped_true": np.empty((n, nv)),
        "lumped_hat": np.empty((n, nv)), "f_hat": np.empty((n, nv)), "xi_hat": np.empty((n, nv)),
        "value": np.empty(n), "wa_norm": np.empty(n), "wc_norm": np.empty(n),
        "saturated": np.zeros(n, dtype=bool),
    }  # fmt: skip

    def record(k: int) -> SimulationResult:
        arrays = {key: val[:k] for key, val in log.items()}
        return SimulationResult(
            **arrays, controller=controller.name, robot=arm.name, dt=dt,
            joint_names=tuple(arm.joint_names), meta={"duration": duration},
        )  # fmt: skip

    controller.reset(0.0, q, v)
    names = arm.joint_names
    every = max(1, n // 100)
    for k in range(n):
        t = k * dt
        ref = reference.sample(t)
        tau = controller.compute(t, q, v, ref)
        applied = plant.applied_torque(tau)
        q_next, v_next, a = plant.step(t, q, v, applied, dt)

        log["q"][k], log["v"][k], log["tau"][k] = q, v, applied
        demand = controller.u_demand
        log["saturated"][k] = bool(np.any(applied != demand)) if demand.shape == applied.shape else False
        q_ref = arm.configuration(ref.s)
        log["q_ref"][k], log["s_ref"][k] = q_ref, ref.s
        log["v_ref"][k], log["a_ref"][k] = ref.s_dot, ref.s_ddot
        log["e"][k] = arm.difference(q_ref, q)
        log["lumped_true"][k] = a - arm.minverse(q) @ applied
        log["f_hat"][k], log["xi_hat"][k] = controller.f_hat, controller.xi_hat
        log["lumped_hat"][k] = controller.lumped_hat
        log["value"][k] = controller.value
        log["wa_norm"][k], log["wc_norm"][k] = controller.weight_norms()

        bad = ~np.isfinite(v_next) | (np.abs(v_next) > max_velocity)
        if bad.any() or not np.all(np.isfinite(q_next)):
            j = int(np.argmax(bad)) if bad.any() else 0
            raise DivergenceError(
                t + dt, names[j], "velocity", float(v_next[j]), result=record(k + 1)
            )
        q, v = q_next, v_next
        if progress is not None and (k % every == 0 or k == n - 1):
            progress(k + 1, n)
    return record(n)
