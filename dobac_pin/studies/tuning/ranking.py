"""The arena, tuned: every controller at its best on each arena arm, at several budgets.

    tuned = tune_arena(["two_link_planar", "ur5"], budgets=(1.5, 3.0, 6.0), trials=30,
                       out="out/arena")
    rows = ranking(tuned["ur5"], budget=3.0)     # best first, by held-out Mz

For each arm (any of the arena's, or any robot name or URDF path:
:func:`~dobac_pin.studies.arena.arena_arm`) and each budget, :func:`tune_arena` runs
:func:`~.tune.tune` on the arm's specification under realistic sensing, into
``out/tuned/ARM/budget-B`` (each its own resumable studies). :func:`ranking` orders the
controllers at one budget by their mean Mz on the held-out seeds.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

from ...plant.sensors import SensorConfig
from ..arena import ARENA_DURATION, CONTROLLERS, arena_arm, arm_spec
from .space import BASELINE
from .tune import tune

BUDGETS = (1.5, 3.0, 6.0)  # the roughness ratios the tuned arena is run at
TUNED_CONTROLLERS = tuple(c for c in CONTROLLERS if c != "oracle")


def arm_folder(arm: str) -> str:
    """A folder name for an arena arm (a URDF path's stem)."""
    return Path(arm).stem if arm.endswith(".urdf") else arm


def tuning_setting(arm: str, duration: float = ARENA_DURATION):
    """The arm's arena specification under realistic sensing, ``duration`` s long."""
    spec = arm_spec(arena_arm(arm).name).with_duration(duration)
    return spec.replace(sensor=SensorConfig.realistic(), controllers=(BASELINE,))


def tune_arena(
    arms: Sequence[str],
    controllers: Sequence[str] | None = None,
    budgets: Sequence[float] = BUDGETS,
    trials: int = 30,
    duration: float = ARENA_DURATION,
    out: str | Path = "out/arena",
    workers: int | None = None,
    executor=None,
    storage: str | None = None,
    progress: bool = False,
    engine: Mapping | None = None,
) -> dict[str, dict[float, dict]]:
    """Tune ``controllers`` (default: the arena's but the oracle) on each arm at each
    budget; returns ``{arm: {budget: tuning record}}`` (:func:`~.tune.tune`). ``engine``:
    the run specification's engine fields (``engine``, ``mujoco_integrator``,
    ``mujoco_model``) the arena's cells run on, so the tuning runs on the same plant."""
    names = list(controllers) if controllers is not None else list(TUNED_CONTROLLERS)
    if BASELINE not in names:
        names.insert(0, BASELINE)
    out = Path(out)
    tuned: dict[str, dict[float, dict]] = {}
    for arm in arms:
        spec = tuning_setting(arm, duration).replace(**(engine or {}))
        loaded = spec.load_arm()
        tuned[arm] = {}
        for budget in budgets:
            folder = out / "tuned" / arm_folder(arm) / f"budget-{budget:g}"
            tuned[arm][float(budget)] = tune(
                spec,
                names,
                arm=loaded,
                out=folder,
                budget=budget,
                trials=trials,
                workers=workers,
                storage=storage,
                executor=executor,
                progress=progress,
            )
    return tuned


def _mean(series: Mapping | None, key: str) -> tuple[float, float]:
    stats = (series or {}).get(f"{key}_stats") or {}
    mean, std = stats.get("mean"), stats.get("std")
    return (math.nan, math.nan) if mean is None else (float(mean), float(std))


def ranking(by_budget: Mapping[float, Mapping], budget: float) -> list[dict]:
    """The controllers of the tuning at ``budget``, best first by their mean held-out Mz:
    each with its tuned gains, Mz [rad] and roughness ratio (mean and std over the
    held-out seeds) tuned and at its defaults; one with no trial within the budget last,
    at its defaults."""
    record = by_budget[float(budget)]
    rows = []
    for name, e in record["controllers"].items():
        tuned = e.get("heldout") if e.get("best") is not None else None
        mz, mz_std = _mean(tuned, "Mz")
        rho, rho_std = _mean(tuned, "roughness_ratio")
        d_mz, d_mz_std = _mean(e["defaults"].get("heldout"), "Mz")
        d_rho, _ = _mean(e["defaults"].get("heldout"), "roughness_ratio")
        rows.append(
            {
                "controller": name,
                "budget": float(budget),
                "gains": (e.get("best") or {}).get("gains"),
                "Mz": mz,
                "Mz_std": mz_std,
                "roughness_ratio": rho,
                "roughness_ratio_std": rho_std,
                "default_Mz": d_mz,
                "default_Mz_std": d_mz_std,
                "default_roughness_ratio": d_rho,
            }
        )
    rows.sort(key=lambda r: (math.isnan(r["Mz"]), r["Mz"] if not math.isnan(r["Mz"]) else 0.0))
    return rows
