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

from collections.abc import Callable
from dataclasses import dataclass, fields, replace

import numpy as np

from .._validation import real_array
from ..control.base import TrackingController
from ..control.layout import OutLayout
from ..control.registry import kernel_code
from ..exceptions import ConfigError
from ..plant.sensors import SensorConfig, SensorModel
from ..plant.unknowns import E_LIMIT
from ..reference.base import Reference, sample_table
from .checks import (
    KEEP,
    check_run,
    check_run_size,
    divergence_error,
    initial_state,
    run_bytes,
    start_tick,
    ticks,
)
from .result import SimulationResult, build_result, log_layout, log_width
from .tick import assemble, fused_parts, stepper_parts

__all__ = [
    "Progress",
    "SimOptions",
    "check_run",
    "check_run_size",
    "divergence_error",
    "final_state",
    "initial_state",
    "run_bytes",
    "run_loop",
    "simulate",
    "start_tick",
    "ticks",
]

Progress = Callable[[int, int], None]


def run_loop(
    n: int,
    dt: float,
    tick: Callable[[int, float], int],
    progress: Progress | None = None,
    first: int = 0,
    block: Callable[[int, int, int, float], int] | None = None,
) -> int:
    """Run ``tick(k, (first + k) dt)`` for k = 0 .. n - 1 (``first``: the absolute tick the
    run starts at); a tick returns -1, or >= 0 when the run must stop there (a
    divergence). Returns the index of the tick that stopped it, or -1.

    ``block(k0, k1, first, dt)``, where given, runs the same ticks k0 .. k1 - 1 at once
    (the compiled loop, :mod:`.native`) and returns -1 or the tick that stopped them; it
    is called between the ticks ``progress`` is reported at, so that the reports come
    as they would tick by tick."""
    every = max(1, n // 100)
    if block is not None:
        k = 0
        while k < n:
            last = min(-(-k // every) * every, n - 1)  # the next tick a report follows
            stop = block(k, last + 1, first, dt)
            if stop >= 0:
                return stop
            if progress is not None:
                progress(last + 1, n)
            k = last + 1
        return -1
    for k in range(n):
        if tick(k, (first + k) * dt) >= 0:
            return k
        if progress is not None and (k % every == 0 or k == n - 1):
            progress(k + 1, n)
    return -1


@dataclass(frozen=True)
class SimOptions:
    """How :func:`simulate` runs the closed loop (every field but the plant, the
    controller, the reference and the duration).

    Attributes:
        q0: The initial configuration, shape (nq,); None: on the reference at ``t0``.
        v0: The initial velocity [rad/s or m/s], shape (nv,); None: the reference's.
        max_velocity: The speed [rad/s or m/s] beyond which a run has diverged.
        record_every: Keep every k-th tick in the result (1: every tick).
        on_divergence: ``"raise"`` a :class:`~dobac_pin.exceptions.DivergenceError`
            carrying the trajectory so far, or ``"return"`` that result, its
            ``divergence`` set.
        fused: Drive the plant's RK4 stages in the loop's own compiled tick where the
            plant allows it; False forces the plant's stepper (the same numbers, digit
            for digit, slower).
        sensor: The sensors and drives between plant and controller
            (:class:`~dobac_pin.plant.sensors.SensorConfig`); None: the controller reads
            the true state and the plant gets its command.
        t0: The absolute time [s] the run starts at, a whole number of control periods.
        keep: What of the controller's state the run starts from: ``"nothing"`` (every
            state reset), ``"learned"`` (the learned weights kept, the rest restarted),
            ``"all"`` (every state as it is: a continuation).
        progress: ``progress(done, total)``, called every 1 % of the ticks.
        monitor: ``monitor(t, q)``, called after every tick with the new true state (a
            live viewer).
        feedforward: A torque [N m] per tick, (n, nv) for the run's n ticks, that the
            law adds to its command before saturating it (the hook:
            :meth:`~dobac_pin.control.TrackingController.set_feedforward`); None: none.
        correction: What is added to the reference the law tracks, per tick: an (n, nv)
            array (to s), or a tuple (ds, ds', ds'') of (n, nv) arrays or None (to s, s'
            and s''). The result's reference and tracking error stay the task's.
        keep_measured: Keep what the controller measured, ``q_m`` and ``v_m`` (delayed,
            quantised, filtered by the sensor model), in the result beside the true
            state (with a sensor model; without one they are the true state and none
            is kept). Off by default: a run's log grows by (nq + nv) / 6 nv or so.
    """

    q0: np.ndarray | None = None
    v0: np.ndarray | None = None
    max_velocity: float = 1e3  # [rad/s or m/s]
    record_every: int = 1
    on_divergence: str = "raise"
    fused: bool = True
    sensor: SensorConfig | None = None
    t0: float = 0.0  # [s]
    keep: str = "nothing"
    progress: Progress | None = None
    monitor: Callable[[float, np.ndarray], None] | None = None
    feedforward: np.ndarray | None = None
    correction: np.ndarray | tuple | None = None
    keep_measured: bool = False

    def check(self) -> None:
        """Refuse (ConfigError) a choice that is not one of the named ones (the numbers
        are checked where they are used: the period, the size, the sensor model)."""
        if self.on_divergence not in ("raise", "return"):
            raise ConfigError("on_divergence", self.on_divergence, "must be 'raise' or 'return'")
        if self.keep not in KEEP:
            raise ConfigError("keep", self.keep, f"must be one of {', '.join(KEEP)}")
        if not isinstance(self.keep_measured, bool):
            raise ConfigError("keep_measured", self.keep_measured, "must be True or False")


OPTION_NAMES = frozenset(f.name for f in fields(SimOptions))


def simulate(
    plant,
    controller: TrackingController,
    reference: Reference,
    duration: float,
    options: SimOptions | None = None,
    **changes,
) -> SimulationResult:
    """Run the closed loop for ``duration`` seconds at the controller's period.

    Each tick the sensors measure the plant's state (the true one without a sensor
    model), the controller acts on the measurement and the reference, the plant
    integrates under the applied torque over one period, and the loop logs a row
    (:mod:`dobac_pin.sim.tick`). The run starts on the reference unless ``q0``, ``v0``
    are given, and stops where its state goes non-finite or its speed exceeds
    ``max_velocity``.

    Args:
        plant: The true arm (:class:`~dobac_pin.plant.Plant`, a
            :class:`~dobac_pin.plant.MujocoPlant` or one's own with a ``stepper(dt)``).
        controller: The controller; its arm and period ``dt`` are the run's.
        reference: The target, sampled at every tick before the run starts.
        duration: The simulated time [s] (a whole number of ticks is run: the nearest).
        options: The run's options (:class:`SimOptions`); None: the defaults.
        **changes: Fields of :class:`SimOptions` to change (``record_every=10``,
            ``sensor=...``, ``t0=...``, ``keep="all"``, ...), over ``options``.

    Returns:
        The run's :class:`~dobac_pin.sim.SimulationResult`; with
        ``on_divergence="return"``, a diverged run's result, its ``divergence`` set.
        ``meta["sensor"]`` records the sensor model; the controller's ``M`` is left at
        the last tick's nominal mass matrix.

    Raises:
        ConfigError: a controller, plant, reference or option that does not fit.
        DivergenceError: the run diverged (``on_divergence="raise"``, the default); its
            ``result`` holds the trajectory so far.

    With ``t0`` the run covers [t0, t0 + duration], the reference and the plant's
    disturbance read at absolute time; with ``keep="all"``, ``t0``, ``q0``, ``v0``
    where a run stopped (:func:`final_state`) it is that run's continuation, bit for bit
    (without a sensor model: the sensors start afresh with every run).
    """
    unknown = sorted(set(changes) - OPTION_NAMES)
    if unknown:
        raise TypeError(f"simulate() got unexpected keyword arguments: {', '.join(unknown)}")
    opts = replace(options or SimOptions(), **changes)
    opts.check()
    arm = controller.arm
    dt = controller.dt
    check_run(arm, reference, opts.max_velocity)
    if controller.kernel is None:
        raise ConfigError("controller", type(controller).__name__, "has no compiled kernel")
    if plant.nq != arm.nq or plant.nv != arm.nv:
        raise ConfigError(
            "plant",
            (plant.nq, plant.nv),
            f"has (nq, nv) = ({plant.nq}, {plant.nv}), the controller's arm ({arm.nq}, {arm.nv})",
        )
    controller.check_plant(plant)
    sensing = None if opts.sensor is None else SensorModel(opts.sensor, arm, dt)
    k0 = start_tick(opts.t0, dt)
    every = opts.record_every
    n, rows = check_run_size(
        "the run", duration, dt, every, arm.nq, arm.nv, controller.out.shape[0]
    )
    t_all = (k0 + np.arange(n)) * dt
    S, SD, SDD = sample_table(reference, t_all)
    q, v = initial_state(arm, S[0], SD[0], opts.q0, opts.v0)
    LOG = np.empty((rows, log_width(arm.nq, arm.nv, controller.out.shape[0])))
    stepper = plant.stepper(dt)
    stepper.load(q, v)
    q, v = stepper.q, stepper.v  # the state lives in the stepper
    FF, tracked = run_schedule(controller, opts, k0, n, (S, SD, SDD))
    code = kernel_code(controller)
    compiled = opts.fused and code is not None and controller.vector_space and stepper.fused
    if compiled:
        parts = fused_parts(
            controller, stepper, code, tracked, LOG, every, opts.max_velocity, sensing
        )
    else:
        parts = stepper_parts(controller, stepper, tracked, LOG, every, opts.max_velocity, sensing)
    measured = None
    if opts.keep_measured and parts.measure is not None:
        measured = keep_measured(parts, rows, every)
    if opts.keep != "all":  # the controller starts from what it reads at the first tick
        q_r, v_r = q, v
        if parts.measure is not None:
            parts.measure(0)  # the sensors at tick 0 (again at the tick: the same values)
            q_r, v_r = parts.measured
        if opts.keep == "nothing":
            controller.reset(t_all[0], q_r.copy(), v_r.copy())
        else:
            controller.restart(t_all[0], q_r.copy(), v_r.copy())
    if FF is not None:
        feed_forward(parts, controller, FF)
    tick, last = assemble(parts, dt, q, opts.monitor)
    native = parts.native if opts.monitor is None else None  # a monitor: Python per tick
    try:
        stop = run_loop(n, dt, tick, opts.progress, first=k0, block=native)
    finally:
        if FF is not None:
            controller.set_feedforward(None)  # the table was this run's
        if native is not None:
            native.hand_back()
    if last[0] is not None:
        controller.M = last[0]
    elif native is not None and n:
        controller.M = native.M
    meta = {
        "duration": duration,
        "record_every": every,
        "control_dt": dt,
        "ticks": n if stop < 0 else stop + 1,
        **getattr(plant, "engine_meta", {}),
    }
    if opts.sensor is not None:
        meta["sensor"] = opts.sensor.record()
    if k0:
        meta["t0"] = float(t_all[0])
    kept = rows if stop < 0 else stop // every + 1
    recorded = (t_all[::every][:kept], (S[::every], SD[::every], SDD[::every]), LOG[:kept])
    error = None
    if stop >= 0:  # the stepper's state is the one that failed the check
        error = divergence_error(arm, q, v, opts.max_velocity, (k0 + stop + 1) * dt)
    result = build_result(
        arm,
        controller.name,
        *recorded,
        dt * every,
        meta,
        divergence=None if error is None else error.record(),
        # the task's error from the true q where the controller's z1 is another (read
        # through sensors, or about a corrected reference)
        sensed=sensing is not None or tracked[0] is not S,
        measured=None if measured is None else tuple(m[:kept] for m in measured),
    )
    if sensing is not None and sensing.beta < 1.0:
        result.saturated = clipped_under_lag(LOG[:kept], arm, stepper.E[E_LIMIT])
    if error is not None and opts.on_divergence == "raise":
        error.result = result
        raise error
    return result


def _table(name: str, table, n: int, nv: int) -> np.ndarray:
    """``table`` as an (n, nv) float array, or ConfigError."""
    arr = real_array(name, table)
    if arr.shape != (n, nv):
        raise ConfigError(
            name,
            f"an array of shape {arr.shape}",
            f"must be (n, nv) = ({n}, {nv}): one row per tick of the run",
        )
    if not np.all(np.isfinite(arr)):
        raise ConfigError(name, "a table", "must hold finite numbers only")
    return arr


def _corrections(name: str, correction, n: int, nv: int) -> list:
    """An option's correction as [ds, ds', ds''] of (n, nv) arrays or None."""
    if correction is None:
        return [None, None, None]
    if isinstance(correction, tuple | list):
        if len(correction) > 3:
            raise ConfigError(name, len(correction), "must be (ds, ds', ds''): at most 3 tables")
        parts = [*correction, *([None] * (3 - len(correction)))]
    else:
        parts = [correction, None, None]
    return [None if p is None else _table(name, p, n, nv) for p in parts]


def run_schedule(controller, opts: SimOptions, k0: int, n: int, reference: tuple):
    """The run's feed-forward table (n, nv) or None, and the reference the law tracks:
    ``reference`` (s, s', s'' by tick) plus the options' and the controller's own
    (:meth:`~dobac_pin.control.TrackingController.schedule`) corrections. Tables of
    another shape than (n, nv), or not finite, raise ConfigError."""
    nv = controller.nv
    # A fresh run (keep="nothing") resets the controller before its first tick, and with
    # it what it learned: none of its own schedule applies (the reset comes later), but
    # the schedule is still held to the run (a table of another length is refused).
    own = controller.schedule(k0, n)
    if opts.keep == "nothing":
        own = None
    FF = None if opts.feedforward is None else _table("feedforward", opts.feedforward, n, nv)
    adds = _corrections("correction", opts.correction, n, nv)
    if own is not None:
        if own.feedforward is not None:
            mine = _table(f"{controller.name}'s feed-forward", own.feedforward, n, nv)
            FF = mine if FF is None else FF + mine
        for i, add in enumerate(
            _corrections(f"{controller.name}'s correction", own.correction, n, nv)
        ):
            if add is not None:
                adds[i] = add if adds[i] is None else adds[i] + add
    tracked = tuple(
        base if add is None else base + add for base, add in zip(reference, adds, strict=True)
    )
    return (None if FF is None else np.ascontiguousarray(FF)), tracked


def feed_forward(parts, controller, FF: np.ndarray) -> None:
    """Make the act part write tick k's feed-forward torque FF[k] into the controller's
    hook before its kernel runs, the hook switched on."""
    act, tau_ff = parts.act, controller.feedforward
    controller.set_feedforward(FF[0])

    def act_fed(k: int, t: float) -> np.ndarray:
        tau_ff[:] = FF[k]
        return act(k, t)

    parts.act = act_fed
    if parts.native is not None:
        parts.native.feed(FF, tau_ff)


def keep_measured(parts, rows: int, every: int) -> tuple[np.ndarray, np.ndarray]:
    """Make the measure part copy (q_m, v_m) on the recorded ticks into two arrays of
    ``rows`` rows, and return them."""
    measure, (q_m, v_m) = parts.measure, parts.measured
    Q_M, V_M = np.empty((rows, q_m.shape[0])), np.empty((rows, v_m.shape[0]))

    def measure_kept(k: int) -> None:
        measure(k)
        if k % every == 0:
            Q_M[k // every] = q_m
            V_M[k // every] = v_m

    parts.measure = measure_kept
    parts.native = None  # the copies are Python's, tick by tick
    return Q_M, V_M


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
