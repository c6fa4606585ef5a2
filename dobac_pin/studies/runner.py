"""Running a specification: each of its controllers on the arm, through the one loop.

:func:`run` is what the command line, the scenarios and sweeps use; every run ends the
same way whether it finished or diverged: a :class:`~dobac_pin.sim.SimulationResult`
(for a divergence, the trajectory up to that tick with its ``divergence`` set) and its
metrics record (:func:`dobac_pin.sim.run_record`: the indices, or the error).

The warnings a run raises (a torque the plant clipped, a run that diverged, and whatever
the library warns about on the way) are kept in :attr:`RunOutcome.warnings` as
``{"category", "message"}`` records for metrics.json and the report, and re-emitted, so
stderr still shows them.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from .._parallel import can_fork, cores, fork_map
from ..exceptions import ConfigError
from ..model.arm import Arm
from ..progress import ProgressBar
from ..sim.batch import simulate_batch
from ..sim.loop import simulate, ticks
from ..sim.metrics import joint_units, run_record, with_roughness_ratios, with_tick_cost
from ..sim.result import SimulationResult
from .bound import BoundSpec
from .build import build_run
from .precompile import warm_up_runs
from .spec import RunSpec

if TYPE_CHECKING:
    from .episodes import Learning


class SaturationWarning(UserWarning):
    """A run's torque was clipped at the URDF's effort limits on some ticks."""


class DivergenceWarning(UserWarning):
    """A run left the admissible region and stopped (its record holds the error)."""


def warning_records(caught: Iterable[warnings.WarningMessage]) -> list[dict]:
    """``{"category", "message"}`` of each caught warning that concerns the user (a
    UserWarning or a RuntimeWarning: not a library's deprecation notice), for metrics.json."""
    return [
        {"category": w.category.__name__, "message": str(w.message)}
        for w in caught
        if issubclass(w.category, (UserWarning, RuntimeWarning))
    ]


class TickClock:
    """The loop's progress callback, passed on to ``bar``, that times the ticks: the loop
    reports after its first tick and then every 1 % of the run (:func:`dobac_pin.sim.run_loop`).

    :meth:`cost_us` is the wall time per tick from the first report to the last: the
    steady loop (controller, plant, log), without what the run does once (the reference's
    table, the controller's set-up, and on the first run in a process the compiled
    kernels' loading from numba's cache, which is seconds against microseconds a tick).
    """

    def __init__(self, bar: Callable[[int, int], None]) -> None:
        self.bar = bar
        self.start = time.perf_counter()
        self.first: tuple[int, float] | None = None
        self.last: tuple[int, float] | None = None

    def __call__(self, done: int, total: int) -> None:
        now = time.perf_counter()
        if self.first is None:
            self.first = (done, now)
        else:
            self.last = (done, now)
        self.bar(done, total)

    def cost_us(self, ticks: int) -> float:
        """[us] per tick: between the first and the last report, or, for a run that
        reported once or never (it stopped at once), its whole wall time over ``ticks``."""
        if self.first is not None and self.last is not None and self.last[0] > self.first[0]:
            return 1e6 * (self.last[1] - self.first[1]) / (self.last[0] - self.first[0])
        return 1e6 * (time.perf_counter() - self.start) / max(ticks, 1)


def _distinct(caught: list) -> list:
    """The caught warnings, each (category, message) once, in order."""
    seen: set = set()
    kept = []
    for w in caught:
        key = (w.category, str(w.message))
        if key not in seen:
            seen.add(key)
            kept.append(w)
    return kept


@dataclass
class RunOutcome:
    """The results of a specification's runs, their metrics records, by run name, and the
    warnings the runs raised (``{"category", "message"}`` records, in order).

    Attributes:
        results: Each run's :class:`~dobac_pin.sim.SimulationResult`, by controller name.
        records: Each run's metrics record (:func:`~dobac_pin.sim.run_record`), by name.
        warnings: The warnings the runs raised, in order.
    """

    results: dict[str, SimulationResult] = field(default_factory=dict)
    records: dict[str, dict] = field(default_factory=dict)
    warnings: list[dict] = field(default_factory=list)

    @property
    def failed(self) -> dict[str, str]:
        """The runs that diverged, with their error."""
        return {k: r["error"] for k, r in self.records.items() if "error" in r}


def run_file(name: str, prefix: str = "", suffix: str = "") -> str:
    """The name of run ``name``'s result file in :func:`run`'s ``out_dir``."""
    return f"{prefix}{name}{suffix}.npz"


def run(
    spec: RunSpec | BoundSpec,
    arm: Arm | None = None,
    out_dir: str | Path | None = None,
    prefix: str = "",
    suffix: str = "",
    progress: bool = False,
    meta: dict | None = None,
    monitor: Callable[[str], Callable | None] | None = None,
    save_every: int | None = None,
    workers: int | None = None,
    learning: Learning | None = None,
) -> RunOutcome:
    """Run every controller of ``spec`` on ``arm`` (default: the arm the spec names).

    With ``out_dir``, each result is saved as ``out_dir/{prefix}{name}{suffix}.npz`` (a diverged
    run's partial trajectory too) and its record names the file. ``meta`` is added to
    each result's metadata; ``monitor(name)`` may return a per-tick callback for that
    run (a live viewer's). The metrics come from the full run; its file keeps every
    ``save_every``-th sample (1: all; None: samples about 5 ms apart, see
    :meth:`~dobac_pin.sim.SimulationResult.save`). The warnings raised on the way are
    recorded in the outcome's ``warnings`` and re-emitted.

    The runs are independent: with ``workers`` > 1 (None: one per core, or 1 with a
    ``monitor``) they run side by side in forked processes
    (:func:`dobac_pin._parallel.fork_map`), with one progress bar for them all; the
    results are the same, bit for bit, as one after the other.

    ``learning`` (:class:`dobac_pin.studies.episodes.Learning`): each controller runs its
    episodes from its initial state and saves its learned state; its result is the last
    episode's, its record gains the learning curve (``episodes``).

    Args:
        spec: What to run (:class:`~dobac_pin.studies.RunSpec`): gains, plant, reference,
            timing and the controllers, by name; or a specification bound to its arm
            (``RunSpec.bind(arm)``), taken as checked, with its arm and reference.
        arm: The true arm; None: the one ``spec.arm`` names (or the bound one's).
        out_dir: A folder to save each run's result in (None: nothing is written).
        prefix: Put before each result file's name, ``{prefix}{name}{suffix}.npz``.
        suffix: Put after it.
        progress: Draw a progress bar on stderr.
        meta: Added to every result's ``meta``.
        monitor: ``monitor(name)`` gives a run's per-tick ``monitor(t, q)`` (a live
            viewer), or None.
        save_every: Keep every k-th sample in the saved files (1: every one; None:
            samples about 5 ms apart).
        workers: Processes to run the controllers in side by side (None: one per core).
        learning: Episodes of learning, and where to save the learned states.

    Returns:
        A :class:`RunOutcome`: the results and the metrics records by controller name
        (a diverged run's record holds its ``error``) and the warnings the runs raised.

    Raises:
        ConfigError: a specification that does not fit the arm.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        outcome = _run_all(
            spec,
            arm,
            out_dir,
            prefix,
            suffix,
            progress,
            meta,
            monitor,
            save_every,
            workers,
            learning,
        )
    caught = _distinct(caught)  # a plant's warning, once for all the runs that built it
    outcome.warnings = warning_records(caught)
    for w in caught:  # stderr still shows them (under the caller's filters)
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno, source=w.source)
    return outcome


def _run_all(
    spec, arm, out_dir, prefix, suffix, progress, meta, monitor, save_every, workers, learning=None
) -> RunOutcome:
    if isinstance(spec, BoundSpec):  # checked on its arm already (RunSpec.bind)
        arm, spec, reference = spec
    else:
        arm = arm if arm is not None else spec.load_arm()
        spec.check_size(arm)
        reference = spec.build_reference(arm)
    names = list(spec.controllers)
    if learning is not None:
        learning.check(spec, arm, reference)
        if out_dir is not None:  # a state saved over a result would be lost
            learning.check_targets(
                {Path(out_dir) / run_file(n, prefix, suffix): f"the result of {n}" for n in names}
            )

    def one(name: str, report=None):
        """One run, start to saved file: (result, record, the warnings it raised)."""
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            plant, controller, _ = build_run(spec, name, arm, reference)
            if report is not None:
                bar = lambda done, total: report(done)  # noqa: E731 - the parent draws
            else:
                bar = ProgressBar(f"{arm.name}: {name}", enabled=progress)
            watch = monitor(name) if monitor is not None else None
            clock = TickClock(bar)
            extra: dict = {}
            if learning is None:
                result = simulate(
                    plant,
                    controller,
                    reference,
                    spec.duration,
                    max_velocity=spec.max_velocity,
                    progress=clock,
                    record_every=spec.record_every,
                    monitor=watch,
                    on_divergence="return",
                    sensor=spec.sensor,
                )
            else:  # the clock counts the ticks of every episode
                result, extra = learning.run(plant, controller, reference, spec, clock, watch)
            cost = clock.cost_us(result.meta["ticks"])
            _finish(result, name, spec, arm, reference, meta)
            record = with_tick_cost(run_record(result, spec.metric_window), cost)
            record["controller"] = name
            record.update(extra)
            if out_dir is not None:
                file = run_file(name, prefix, suffix)
                result.save(Path(out_dir) / file, every=save_every)
                record["file"] = file
        said = [(w.category, str(w.message), w.filename, w.lineno) for w in caught]
        return result, record, said

    if workers is None:
        workers = 1 if monitor is not None else cores()
    if monitor is not None and workers > 1:
        raise ConfigError(
            "workers",
            workers,
            "must be 1 with a monitor (a live viewer follows the runs in this process)",
        )
    parallel = min(workers, len(names)) > 1 and can_fork()
    if parallel:
        warm_up_runs(spec, arm, reference, names)  # a shared kernel compiled once, not per run
        total = len(names) * ticks(spec.duration, spec.law.dt, spec.record_every)[0]
        total *= learning.episodes if learning is not None else 1
        bar = ProgressBar(f"{arm.name}: {len(names)} runs", enabled=progress)
        done = fork_map(one, names, workers, progress=lambda n: bar(n, total))
    else:
        done = [one(name) for name in names]
    outcome = RunOutcome()
    for name, (result, record, said) in zip(names, done, strict=True):
        for category, message, filename, lineno in said:  # in the runs' order
            warnings.warn_explicit(message, category, filename, lineno)
        outcome.results[name] = result
        outcome.records[name] = record
        _warn_about(name, record)
    with_roughness_ratios(outcome.records)  # where pd ran beside the others
    return outcome


def _warn_about(name: str, record: dict) -> None:
    if "error" in record:
        warnings.warn(f"{name}: {record['error']}", DivergenceWarning, stacklevel=4)
    elif record.get("saturated_fraction", 0.0) > 0:
        share = record["saturated_fraction"]
        shown = f"{share:.1%}" if share >= 1e-3 else f"{100 * share:.2g} %"  # never "0.0%"
        warnings.warn(
            f"{name} saturated the torque on {shown} of the ticks (effort limits of the URDF)",
            SaturationWarning,
            stacklevel=4,
        )


def _finish(result: SimulationResult, name: str, spec: RunSpec, arm: Arm, reference, meta) -> None:
    result.controller = name
    result.meta.update(
        {"robot": arm.name, "reference": type(reference).__name__, "joint_units": joint_units(arm)}
    )
    if spec.study:
        result.meta["study"] = spec.study
    if getattr(reference, "frame", None) is not None:  # a task-space path (TaskSpace)
        result.meta["reference_frame"] = reference.frame
    if spec.model_error is not None:
        result.meta["model_error"] = spec.model_error.record()
    result.meta.update(meta or {})


def run_batch(
    specs: list[RunSpec], name: str, arm: Arm, threads: int | None = None
) -> list[SimulationResult]:
    """The controller ``name`` of each specification, as one batched rollout
    (:func:`dobac_pin.sim.simulate_batch`): the specifications must share the
    reference, the duration and the controller's sizes, and have neither a sensor model
    nor a model error (batches run neither: refused, ConfigError)."""
    if any(spec.engine != "pinocchio" for spec in specs):
        raise ConfigError(
            "engine",
            specs[0].engine,
            "batched rollouts run on the Pinocchio plant only: run the points one by one (run)",
        )
    specs[0].check_size(arm, runs=len(specs))
    for spec in specs:
        if spec.model_error is not None:
            raise ConfigError(
                "model_error",
                spec.model_error,
                "batched rollouts run the "
                "controllers on the plants' own arm: run a specification with "
                "a model error with run(), one run at a time",
            )
    reference = specs[0].build_reference(arm)
    runs = [build_run(spec, name, arm, reference) for spec in specs]
    sensor = next((spec.sensor for spec in specs if spec.sensor is not None), None)
    results = simulate_batch(
        [p for p, _, _ in runs],
        [c for _, c, _ in runs],
        reference,
        specs[0].duration,
        threads=threads,
        record_every=specs[0].record_every,
        max_velocity=specs[0].max_velocity,
        sensor=sensor,
    )
    for result, spec in zip(results, specs, strict=True):
        _finish(result, name, spec, arm, reference, None)
    return results
