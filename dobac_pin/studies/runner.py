"""Running a specification: each of its controllers on the arm, through the one loop.

:func:`run` is what the command line, the scenarios and sweeps use; every run ends the
same way whether it finished or diverged: a :class:`~dobac_pin.sim.SimulationResult`
(for a divergence, the trajectory up to that tick with its ``divergence`` set) and its
metrics record (:func:`dobac_pin.sim.run_record`: the indices, or the error).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from ..control.registry import make_controller
from ..model.arm import Arm
from ..plant.pinocchio_plant import Plant
from ..progress import ProgressBar
from ..sim.batch import simulate_batch
from ..sim.loop import simulate
from ..sim.metrics import run_record
from ..sim.result import SimulationResult
from .spec import RunSpec


@dataclass
class RunOutcome:
    """The results of a specification's runs and their metrics records, by run name."""

    results: dict[str, SimulationResult] = field(default_factory=dict)
    records: dict[str, dict] = field(default_factory=dict)

    @property
    def failed(self) -> dict[str, str]:
        """The runs that diverged, with their error."""
        return {k: r["error"] for k, r in self.records.items() if "error" in r}


def build_run(spec: RunSpec, name: str, arm: Arm, reference=None):
    """The plant and controller of one run of ``spec`` (the controller named ``name``)."""
    reference = reference if reference is not None else spec.build_reference(arm)
    plant = Plant(arm, spec.plant)
    controller = make_controller(name, arm, spec.controller, reference, spec.duration, plant=plant)
    return plant, controller, reference


def run(
    spec: RunSpec,
    arm: Arm | None = None,
    out_dir: str | Path | None = None,
    prefix: str = "",
    suffix: str = "",
    progress: bool = False,
    meta: dict | None = None,
    monitor: Callable[[str], Callable | None] | None = None,
) -> RunOutcome:
    """Run every controller of ``spec`` on ``arm`` (default: the arm the spec names).

    With ``out_dir``, each result is saved as ``out_dir/{prefix}{name}{suffix}.npz`` (a diverged
    run's partial trajectory too) and its record names the file. ``meta`` is added to
    each result's metadata; ``monitor(name)`` may return a per-tick callback for that
    run (a live viewer's).
    """
    arm = arm if arm is not None else spec.load_arm()
    spec.check_size(arm)
    reference = spec.build_reference(arm)
    outcome = RunOutcome()
    for name in spec.controllers:
        plant, controller, _ = build_run(spec, name, arm, reference)
        bar = ProgressBar(f"{arm.name}: {name}", enabled=progress)
        result = simulate(plant, controller, reference, spec.duration,
                          max_velocity=spec.max_velocity, progress=bar,
                          record_every=spec.record_every,
                          monitor=monitor(name) if monitor is not None else None,
                          on_divergence="return")  # fmt: skip
        _finish(result, name, spec, arm, reference, meta)
        record = run_record(result, spec.metric_window)
        record["controller"] = name
        if out_dir is not None:
            file = f"{prefix}{name}{suffix}.npz"
            result.save(Path(out_dir) / file)
            record["file"] = file
        outcome.results[name] = result
        outcome.records[name] = record
    return outcome


def _finish(result: SimulationResult, name: str, spec: RunSpec, arm: Arm, reference, meta) -> None:
    result.controller = name
    result.meta.update({"robot": arm.name, "reference": type(reference).__name__})
    if spec.study:
        result.meta["study"] = spec.study
    result.meta.update(meta or {})


def run_batch(specs: list[RunSpec], name: str, arm: Arm, threads: int | None = None) -> list[SimulationResult]:
    """The controller ``name`` of each specification, as one batched rollout
    (:func:`dobac_pin.sim.simulate_batch`): the specifications must share the
    reference, the duration and the controller's sizes."""
    specs[0].check_size(arm, runs=len(specs))
    reference = specs[0].build_reference(arm)
    runs = [build_run(spec, name, arm, reference) for spec in specs]
    results = simulate_batch([p for p, _, _ in runs], [c for _, c, _ in runs], reference,
                             specs[0].duration, threads=threads, record_every=specs[0].record_every,
                             max_velocity=specs[0].max_velocity)  # fmt: skip
    for result, spec in zip(results, specs, strict=True):
        _finish(result, name, spec, arm, reference, None)
    return results
