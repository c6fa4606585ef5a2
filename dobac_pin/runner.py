"""Run a study's controllers, save each result and its metrics: what the scenarios share."""

from __future__ import annotations

from pathlib import Path

from .arm import Arm
from .controllers import canonical_name, make_controller
from .exceptions import DivergenceError
from .metrics import summary
from .plant import Plant
from .presets import Study
from .progress import ProgressBar
from .result import SimulationResult
from .simulation import simulate


def run_one(
    study: Study, controller: str, arm: Arm | None = None, progress: bool = False,
    label: str | None = None,
) -> SimulationResult:  # fmt: skip
    """One closed-loop run of ``controller`` on the study's arm, plant and reference."""
    arm = arm or study.arm()
    plant = Plant(arm, study.plant)
    ctrl = make_controller(
        controller, arm, study.controller, study.reference, study.duration, plant=plant
    )
    bar = ProgressBar(label or canonical_name(controller), enabled=progress)
    result = simulate(plant, ctrl, study.reference, study.duration, progress=bar)
    result.meta.update({"study": study.name, "robot": study.robot})
    return result


def run_and_save(
    study: Study, controller: str, out_dir: Path, run_name: str, arm: Arm | None = None,
    progress: bool = False, window: float | None = None,
) -> tuple[SimulationResult, dict]:  # fmt: skip
    """Run, write ``out_dir/run_name.npz`` atomically, and return the result and its metrics."""
    result = run_one(study, controller, arm=arm, progress=progress, label=run_name)
    result.save(Path(out_dir) / f"{run_name}.npz")
    record = summary(result, study.window if window is None else window)
    record["file"] = f"{run_name}.npz"
    return result, record


def run_settings(
    arm: Arm, settings, reference, out_dir: Path, prefix: str = "", progress: bool = False,
    meta: dict | None = None, plant_hook=None,
) -> tuple[dict[str, SimulationResult], dict[str, dict]]:  # fmt: skip
    """Run every controller of ``settings`` (a RunSettings) on the arm; save each result as
    ``out_dir/{prefix}{name}.npz`` and return the results and their metrics records.

    A run that diverges keeps its trajectory up to that point (saved too) and is
    recorded with its error instead of metrics; the others go on. ``meta`` is added to
    each result's metadata; ``plant_hook(plant)`` may wrap each plant (live streaming).
    """
    results, runs = {}, {}
    window = settings.metric_window
    for name in settings.controllers:
        plant = Plant(arm, settings.plant)
        ctrl = make_controller(name, arm, settings.controller, reference, settings.duration,
                               plant=plant)  # fmt: skip
        if plant_hook is not None:
            plant = plant_hook(plant)
        bar = ProgressBar(f"{arm.name}: {name}", enabled=progress)
        file = f"{prefix}{name}.npz"
        try:
            result = simulate(plant, ctrl, reference, settings.duration,
                              max_velocity=settings.max_velocity, progress=bar)  # fmt: skip
        except DivergenceError as exc:
            exc.result.controller = name
            exc.result.meta.update(meta or {})
            exc.result.save(Path(out_dir) / file)
            runs[name] = {"controller": name, "error": str(exc), "file": file}
            continue
        result.controller = name
        result.meta.update(
            {"robot": arm.name, "reference": type(reference).__name__, **(meta or {})}
        )
        result.save(Path(out_dir) / file)
        results[name] = result
        runs[name] = {**summary(result, window), "controller": name, "file": file}
    return results, runs
