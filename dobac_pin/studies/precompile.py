"""Compile the kernels once, ahead of the first run, on every core.

numba compiles a kernel on its first call and keeps it in its on-disk cache (``cache=True``),
from which every later process loads it in milliseconds. A first run therefore pays the
compilation of what it uses: tens of seconds, against a few for the run itself.
:func:`precompile` pays it once, right after installing (``dobac-pin compile``, part of
the README's set-up), by running a couple of ticks of every kind a run can take (the fused
tick, the stepper tick, the sensed tick, a batch) with every controller, the controllers
split over the cores in forked processes. Afterwards a first run loads everything from
the cache, as any later one does.

The cache lives where numba keeps it (``__pycache__`` beside the sources, or
``NUMBA_CACHE_DIR``); an edit to a source file recompiles that file's functions on their
next call, as numba always does.
"""

from __future__ import annotations

import time
import warnings

from .._parallel import cores, fork_map
from ..control.registry import KERNEL_CLASSES, REGISTRY, make_controller
from ..plant.pinocchio_plant import Plant
from ..plant.sensors import SensorConfig
from ..sim import simulate, simulate_batch
from .presets import paper_simulation

TICKS = 2  # each warm-up run's length [control periods]
KINDS = ("fused", "stepper", "sensed")  # the single-run ticks (dobac_pin.sim.simulate)


def tasks() -> list[tuple[str, str]]:
    """(controller, kind) of every warm-up: the single-run ticks of one controller of
    each kernel, and one batch (whose compiled dispatch holds every kernel), the batch
    first: it is the longest compilation."""
    names = [next(e.name for e in REGISTRY.values() if e.cls is cls) for cls in KERNEL_CLASSES]
    return [(names[0], "batch")] + [(name, kind) for name in names for kind in KINDS]


def warm_up(task: tuple[str, str]) -> float:
    """Run ``task`` (controller, kind) for :data:`TICKS` ticks of the paper's simulation:
    what compiles (or loads) its kernels. Returns its wall time [s]."""
    name, kind = task
    start = time.perf_counter()
    study = paper_simulation()
    arm = study.load_arm()
    dt = study.law.dt
    duration = TICKS * dt
    plant = Plant(arm, study.plant)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        controller = make_controller(
            name, arm, study.law, study.reference, duration, plant=plant, gains=study.gains
        )
        if kind == "batch":
            other = make_controller(
                name, arm, study.law, study.reference, duration, gains=study.gains
            )
            simulate_batch(
                [plant, Plant(arm, study.plant)], [controller, other], study.reference, duration
            )
        else:
            simulate(
                plant,
                controller,
                study.reference,
                duration,
                fused=kind != "stepper",
                sensor=SensorConfig() if kind == "sensed" else None,
            )
    return time.perf_counter() - start


def precompile(workers: int | None = None) -> dict[str, float]:
    """Compile (or load from numba's cache) every kernel a run can use, on ``workers``
    forked processes (None: one per core). Returns each warm-up's wall time [s] by
    ``controller/kind``."""
    todo = tasks()
    walls = fork_map(warm_up, todo, workers if workers is not None else cores())
    return {f"{name}/{kind}": wall for (name, kind), wall in zip(todo, walls, strict=True)}
