"""Run a study's controllers, save each result and its metrics: what the scenarios share."""

from __future__ import annotations

from pathlib import Path

from .arm import Arm
from .controllers import canonical_name, make_controller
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
