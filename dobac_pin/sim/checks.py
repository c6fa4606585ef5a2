"""What a run checks before it starts: its size in ticks and memory, its start, its
initial state; and the error of a run that left the admissible region."""

from __future__ import annotations

import math

import numpy as np

from .._validation import check_allocation, check_count, memory_budget
from ..exceptions import ConfigError, DivergenceError
from ..reference.base import Reference
from ._kernels import diverged
from .result import log_width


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


def ticks(duration: float, dt: float, record_every: int = 1) -> tuple[int, int]:
    """The number of control ticks of a run and of the rows it records."""
    if not (isinstance(duration, int | float) and math.isfinite(duration) and duration > 0):
        raise ConfigError("duration", duration, "must be finite and > 0 [s]")
    if duration < dt:
        raise ConfigError("duration", duration, f"is shorter than one control period ({dt} s)")
    every = check_count("record_every", record_every)
    n = int(round(duration / dt))
    return n, (n + every - 1) // every


def whole_ticks(duration: float, dt: float) -> int:
    """The number of control ticks of a run specified to last ``duration`` [s] at ``dt``:
    at least 2 (a closed loop), and ``duration`` a whole number of periods (a
    specification does not round its duration as :func:`ticks` does)."""
    if duration < dt:
        raise ConfigError("duration", duration, f"is shorter than dt ({dt} s)")
    n, _ = ticks(duration, dt)
    if n < 2:
        raise ConfigError(
            "duration",
            duration,
            f"is one control period (dt = {dt:g} s): a closed loop needs >= 2 ticks",
        )
    if abs(n * dt - duration) > 1e-6 * dt + 1e-12 * duration:
        raise ConfigError(
            "duration",
            duration,
            f"is not a whole number of control "
            f"periods (dt = {dt:g} s): the run would last {n * dt:.6g} s; "
            "give a multiple of dt",
        )
    return n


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
