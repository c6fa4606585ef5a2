"""One trial's run, and many of them side by side: what a study asks to be judged.

A *job* is ``(spec, controller, episodes)``: controller ``controller`` on the
specification's arm and setting, run ``episodes`` times from what it learned if it learns
(judged at its last episode), else once. :func:`trial_record` runs one and returns its
figures (worst-joint Mz and roughness), or its error for a run that diverged or ended
non-finite: a failed trial, never an exception. :class:`Judge` runs a list of jobs on
forked worker processes (:func:`dobac_pin._parallel.fork_map`: each starts with the arm
and the compiled kernels loaded), or on an executor's workers (a Dask cluster's:
:func:`run_job` is module-level and loads the arm itself).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from functools import lru_cache

from ..._parallel import cores, fork_map
from ...exceptions import DivergenceError, DobacError
from ...model.arm import Arm
from ..episodes import Learning
from ..runner import run
from ..spec import ArmSource, RunSpec
from .space import learns

Job = tuple[RunSpec, str, int]


@lru_cache(maxsize=4)
def _arm(source: ArmSource) -> Arm:
    return source.load()


def trial_record(spec: RunSpec, controller: str, episodes: int = 1, arm: Arm | None = None) -> dict:
    """Run ``controller`` on ``spec`` (``episodes`` episodes if it learns) and return
    ``{"Mz": worst joint's Mz [rad or m], "roughness": worst joint's roughness [N m],
    "Mz_joints", "roughness_joints"}``, or ``{"error": why}`` for a run that diverged or
    whose figures are not finite. The runs' warnings (a clipped torque) are not shown: a
    study runs hundreds."""
    arm = arm if arm is not None else _arm(spec.arm)
    learning = Learning(episodes) if episodes > 1 and learns(controller) else None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            outcome = run(
                spec.replace(controllers=(controller,)), arm, workers=1, learning=learning
            )
        except DivergenceError as exc:
            return {"error": str(exc)}
        except DobacError as exc:  # a run its settings refuse (a gain out of its range)
            return {"error": f"refused: {exc}"}
    record = outcome.records[controller]
    if "error" in record:
        return {"error": str(record["error"])}
    mz, rough = max(record["Mz"]), max(record["roughness"])
    if not (math.isfinite(mz) and math.isfinite(rough)):
        return {"error": f"non-finite figures (Mz {mz}, roughness {rough})"}
    return {
        "Mz": float(mz),
        "roughness": float(rough),
        "Mz_joints": [float(x) for x in record["Mz"]],
        "roughness_joints": [float(x) for x in record["roughness"]],
    }


def run_job(job: Job) -> dict:
    """:func:`trial_record` of one job, for an executor's worker (it loads the arm the
    specification names, once per process)."""
    spec, controller, episodes = job
    return trial_record(spec, controller, episodes)


class Judge:
    """Runs jobs side by side: on ``workers`` forked processes (None: the cores), or on
    ``executor`` (anything with ``map``, e.g. a Dask client's ``get_executor()``)."""

    def __init__(self, arm: Arm, workers: int | None = None, executor=None) -> None:
        self.arm = arm
        self.workers = workers if workers is not None else cores()
        self.executor = executor

    def __call__(self, jobs: Sequence[Job]) -> list[dict]:
        jobs = list(jobs)
        if not jobs:
            return []
        if self.executor is not None:
            return list(self.executor.map(run_job, jobs))
        arm = self.arm
        return fork_map(lambda job: trial_record(*job, arm=arm), jobs, self.workers)
