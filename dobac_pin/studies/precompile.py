"""Compile the kernels once, ahead of the first run, on every core.

numba compiles a kernel on its first call and keeps it in its on-disk cache (``cache=True``),
from which every later process loads it in milliseconds. A first run therefore pays the
compilation of what it uses: tens of seconds, against a few for the run itself.
:func:`precompile` pays it once, right after installing (``dobac-pin compile``, part of
the README's set-up), by running a couple of ticks of every kind a run can take (the fused
tick, in the compiled loop and from Python, the stepper tick, the sensed tick, a batch)
with every controller, the controllers
split over the cores in forked processes. Afterwards a first run loads everything from
the cache, as any later one does. Without it, :func:`warm_up_runs` at least compiles a
kernel that several runs of a study share once, before they fork, not once per run.

The cache lives in one folder per version of the compiled code
(:mod:`dobac_pin._numba_cache`): an edit of any compiled module, or an upgrade, compiles
afresh into a new folder, and :func:`precompile` is worth running again after it.
"""

from __future__ import annotations

import time
import warnings
from collections import Counter

from .._parallel import cores, fork_map
from ..control.registry import KERNEL_CLASSES, REGISTRY, canonical_name, make_controller
from ..plant.pinocchio_plant import Plant
from ..plant.sensors import SensorConfig
from ..sim import simulate, simulate_batch
from .build import build_run
from .presets import paper_simulation
from .spec import RunSpec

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
            sensor = SensorConfig() if kind == "sensed" else None
            fused = kind != "stepper"
            simulate(plant, controller, study.reference, duration, fused=fused, sensor=sensor)
            if fused:  # the same tick driven from Python (a monitor: a live viewer's runs)
                simulate(
                    plant,
                    controller,
                    study.reference,
                    duration,
                    sensor=sensor,
                    monitor=_watch,
                )
    return time.perf_counter() - start


def _watch(t: float, q) -> None:
    """A monitor that looks at nothing: it makes a warm-up take the Python tick, whose
    compiled starts the compiled loop's runs do not compile (they are inlined there)."""


def precompile(workers: int | None = None) -> dict[str, float]:
    """Compile (or load from numba's cache) every kernel a run can use, on ``workers``
    forked processes (None: one per core). Returns each warm-up's wall time [s] by
    ``controller/kind``."""
    todo = tasks()
    walls = fork_map(warm_up, todo, workers if workers is not None else cores())
    return {f"{name}/{kind}": wall for (name, kind), wall in zip(todo, walls, strict=True)}


def warm_up_runs(spec: RunSpec, arm, reference, names) -> list[str]:
    """Compile (or load from numba's cache) in this process the kernels that several of
    the runs ``names`` of ``spec`` share, by running :data:`TICKS` ticks of the first run
    of each (the spec's own plant, sensors and reference: the very tick kind its runs
    take). Returns the names run, one per shared kernel.

    What :func:`dobac_pin.studies.run` does before it forks its runs side by side: the
    runs of a shared kernel then find it in memory. Without it, on a first run (nothing
    in the cache) each of them compiled the kernel in its own process at the same time
    (Controllers 1 and 2 of the paper's study: DOBAC's kernel, most of the compile time,
    twice: twice the CPU time for the same wall time). A kernel that one run alone uses
    still compiles in that run's process, beside the others."""
    kernel_of = {name: REGISTRY[canonical_name(name)].cls.kernel for name in names}
    uses = Counter(kernel_of.values())
    kernels: set = set()
    warmed = []
    for name in names:
        kernel = kernel_of[name]
        if uses[kernel] < 2 or kernel in kernels:
            continue
        kernels.add(kernel)
        warmed.append(name)
        plant, controller, _ = build_run(spec, name, arm, reference)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a clipped torque, a divergence: no matter
            simulate(
                plant,
                controller,
                reference,
                TICKS * spec.law.dt,
                sensor=spec.sensor,
                on_divergence="return",
            )
    return warmed
