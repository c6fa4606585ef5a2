"""The controller arena: every controller on every arm under every condition, one rule.

    cells = arena_cells(duration=10.0) + encoder_cells(duration=10.0)
    records = sweep(arena_point, cells, out="arena.jsonl")
    table = arena_table.assemble(records)  # controllers x (arm, condition), ratios to pd

A *cell* is one closed-loop run: a controller of :data:`CONTROLLERS` on an arm of
:data:`ARMS` under a condition of :data:`CONDITIONS` (docs/arena.md):

- ``ideal``: the arm's own specification (the paper's reproduction for the paper's arms):
  the controller reads the exact joint angles and velocities, no delay.
- ``realistic``: the same, seen through ``SensorConfig.realistic()`` (encoder
  quantisation, noise, velocity from the measured angles, delay, actuator lag).
- ``realistic_mismatch``: realistic sensing, plus a 1 kg point payload at the arm's tool
  frame (on the true plant, beside the payloads the arm's specification already has: the
  rig then carries 2 kg) and a nominal model whose links' masses, centres of mass and
  inertias are off by up to 20 % (``NominalError(0.2, seed=0)``).

One tuning rule: each arm's gains are those of its specification (the paper's law, and
the paper's gains for DOBAC and dob, on the paper's arms; each controller's defaults,
:func:`~dobac_pin.studies.defaults.defaults_for`, for UR5 and Panda), the same for every
condition; nothing is tuned per cell.

Each cell is a parameter set of :func:`~dobac_pin.studies.sweep.sweep` run by the
module-level :func:`arena_point` (so any executor runs it, a Dask cluster too): its record
is the run's metrics record (:func:`dobac_pin.sim.run_record`: Mz, the RMS torque, the
torque's total variation per second, the actor's share, the tick cost), or the error of a
run that diverged. A cell's parameters carry a fingerprint of the run specification it
stands for, so that records of an arena defined otherwise (other gains, another sensor
preset) are never taken for this one's when a sweep file is resumed.

The encoder study (:func:`encoder_cells`) is made of cells too: the paper's arm under the
realistic condition with one sensor setting changed (the counts per revolution, or the
delay).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

from ..control.registry import ALIASES, REGISTRY, canonical_name
from ..exceptions import ConfigError, DobacError, shown
from ..model.perturb import NominalError
from ..plant.sensors import SensorConfig
from .defaults import defaults_for
from .presets import paper_payload, paper_simulation
from .spec import ArmSource, RunSpec
from .sweep import run_point

ARENA_DURATION = 10.0  # [s] each cell's run; the metrics over its second half

# The controllers, in the table's order (the registry's: no compensation, the model-based
# baseline, the momentum observer, linear ADRC, DOBAC's observer alone, DOBAC, model-aware
# DOBAC, and the law fed the true f + d): every entry that enters the arena, by its short name.
CONTROLLERS = tuple(e.short for e in REGISTRY.values() if e.arena)

# Panda's two finger joints (the second mimics the first) are locked at home: the arena
# controls the 7-joint arm, not its gripper.
PANDA_FINGERS = ("panda_finger_joint1", "panda_finger_joint2")


def _paper_arm() -> RunSpec:
    return paper_simulation()


def _rig_1kg() -> RunSpec:
    return paper_payload(1.0)


def _defaults(source: ArmSource) -> Callable[[], RunSpec]:
    def spec() -> RunSpec:
        return defaults_for(source.load(), source)

    return spec


@dataclass(frozen=True)
class ArenaArm:
    """An arm of the arena: its name, its title in tables and figures, and its run
    specification (gains, plant, reference) as ``make()`` gives it."""

    name: str
    title: str
    make: Callable[[], RunSpec] = field(repr=False, compare=False)


ARMS: dict[str, ArenaArm] = {
    a.name: a
    for a in (
        ArenaArm("two_link_planar", "2-DOF arm (paper)", _paper_arm),
        ArenaArm("single_link", "1-DOF rig, 1 kg", _rig_1kg),
        ArenaArm("ur5", "UR5", _defaults(ArmSource("ur5"))),
        ArenaArm("panda", "Panda", _defaults(ArmSource("panda", lock=PANDA_FINGERS))),
    )
}

# name -> title. The payload [kg] at the tool and the nominal model's relative error of
# the last condition.
CONDITIONS = {
    "ideal": "ideal",
    "realistic": "realistic sensing",
    "realistic_mismatch": "realistic + 1 kg + 20 % inertia",
}
MISMATCH_PAYLOAD = 1.0  # [kg] at the arm's tool frame
MISMATCH_RELATIVE = 0.2  # the nominal model's links off by up to 20 %
MISMATCH_SEED = 0

# The encoder study: the paper's arm, model-aware DOBAC, the realistic sensing with one
# setting changed at a time.
ENCODER_ARM = "two_link_planar"
ENCODER_CONTROLLER = "dobac_model"
ENCODER_COUNTS = tuple(2**k for k in range(10, 21))  # counts per revolution, 2^10 .. 2^20
# [ticks] 0 to 4 (a controller's computation delay), then on to 64 (32 ms), where the loops
# lose the arm: the observer's before the feedback's (docs/arena.md)
ENCODER_DELAYS = (0, 1, 2, 3, 4, 8, 16, 32, 48, 64)
SENSOR_SWEEPS = ("counts", "delay")  # the settings an encoder cell may change

CELL_KEYS = frozenset(
    {
        "arm",
        "controller",
        "condition",
        "duration",
        "sensor",
        "spec",
        "engine",
        "integrator",
        "mjcf",
        "gains",
    }
)


def _choice(kind: str, value, valid: Iterable[str]) -> str:
    valid = list(valid)
    if value not in valid:
        raise ConfigError(kind, value, f"must be one of {', '.join(valid)}")
    return value


def arena_arm(name: str) -> ArenaArm:
    """The arena's arm ``name``: one of :data:`ARMS`, or any other robot name or URDF
    path, with the specification derived from its model (:func:`defaults_for`), titled
    by its name (a path by its file's stem)."""
    if name in ARMS:
        return ARMS[name]
    if not isinstance(name, str) or not name:
        raise ConfigError("arm", name, "must name a robot or a URDF file")
    title = Path(name).stem if name.endswith(".urdf") else name
    return ArenaArm(name, title, _defaults(ArmSource(name)))


@lru_cache(maxsize=8)
def loaded_arm(name: str):
    """The arena's arm ``name``, loaded (once per process)."""
    return arm_spec(name).load_arm()


@lru_cache(maxsize=8)
def arm_spec(name: str) -> RunSpec:
    """The run specification of the arena's arm ``name`` (:func:`arena_arm`; loaded once
    per process)."""
    return arena_arm(name).make()


def condition_spec(
    spec: RunSpec, condition: str, sensor: Mapping | None = None
) -> tuple[RunSpec, float]:
    """``spec`` under ``condition``, and the payload [kg] the condition puts at the tool.

    ``sensor``: settings of the realistic ``SensorConfig`` to change (an encoder cell's,
    e.g. ``{"counts": 1024}``); not for the ideal condition, which has no sensor model."""
    _choice("condition", condition, CONDITIONS)
    if condition == "ideal":
        if sensor:
            raise ConfigError(
                "sensor",
                dict(sensor),
                "changes the sensor model of a realistic condition; the ideal one has none",
            )
        return spec, 0.0
    config = SensorConfig.realistic()
    if sensor:
        try:
            config = dataclasses.replace(config, **dict(sensor))
        except TypeError as exc:  # a field SensorConfig does not have
            reason = f"is not a SensorConfig change ({exc})"
            raise ConfigError("sensor", dict(sensor), reason) from None
    spec = spec.replace(sensor=config)
    if condition == "realistic":
        return spec, 0.0
    error = NominalError(MISMATCH_RELATIVE, seed=MISMATCH_SEED)
    return spec.replace(model_error=error), MISMATCH_PAYLOAD


def cell_run(params: Mapping) -> tuple[RunSpec, dict]:
    """The run specification and the grid point (:func:`~dobac_pin.studies.sweep.point_spec`)
    of a cell: what :func:`arena_point` hands to :func:`~dobac_pin.studies.sweep.run_point`."""
    unknown = set(params) - CELL_KEYS
    missing = {"arm", "controller", "condition", "duration"} - set(params)
    if unknown or missing:
        lacks = f" (missing {', '.join(sorted(missing))})" if missing else ""
        raise ConfigError("cell", dict(params), f"takes {', '.join(sorted(CELL_KEYS))}{lacks}")
    spec = arm_spec(params["arm"]).with_duration(float(params["duration"]))
    if {"engine", "integrator", "mjcf"} & set(params):  # the true plant in another engine
        spec = spec.replace(
            engine=params.get("engine", spec.engine),
            mujoco_integrator=params.get("integrator", spec.mujoco_integrator),
            mujoco_model=params.get("mjcf", spec.mujoco_model),
        )
    if params.get("gains"):  # the controller's gains by name (a tuning's, --gains FILE)
        name = params["controller"]
        spec = spec.with_gains({f"{name}.{k}": v for k, v in dict(params["gains"]).items()})
    spec, payload = condition_spec(spec, params["condition"], params.get("sensor"))
    return spec, {"controller": params["controller"], "payload": payload}


def fingerprint(spec: RunSpec, point: Mapping) -> str:
    """What a cell runs, hashed: the specification's fields (gains, plant, reference,
    timing, sensor model, model error) and the grid point."""
    text = repr(spec) + json.dumps(dict(point), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def stamped(params: Mapping) -> dict:
    """The cell with its ``spec`` fingerprint (what :func:`arena_point` checks); builds
    the cell's specification, so a cell that cannot run is refused here, before any runs."""
    cell = {k: v for k, v in params.items() if k != "spec"}
    spec, point = cell_run(cell)
    if cell.get("gains"):  # given gains (--gains FILE) sized for this arm's joints
        spec.check_joint_vectors(loaded_arm(cell["arm"]))
    return {**cell, "spec": fingerprint(spec, point)}


def arena_point(params: Mapping) -> dict:
    """One cell (a sweep worker's job): its run's metrics record, or for a run that
    diverged the error and its facts (:func:`dobac_pin.sim.run_record`).

    params: ``arm`` (:data:`ARMS`), ``controller``, ``condition`` (:data:`CONDITIONS`),
    ``duration`` [s], optionally ``sensor`` (changes of the realistic sensor model) and
    ``spec`` (the fingerprint :func:`stamped` gives: a worker whose arena defines the cell
    otherwise, another dobac-pin, refuses it)."""
    spec, point = cell_run(params)
    if "spec" in params and params["spec"] != fingerprint(spec, point):
        raise ConfigError(
            "cell",
            dict(params),
            "is defined otherwise in this worker's "
            "dobac-pin (another version?): its fingerprint differs",
        )
    return run_point(spec, None, point)


def _names(kind: str, given: Sequence[str] | None, valid: Iterable[str]) -> list[str]:
    valid = list(valid)
    names = list(valid if given is None else given)
    if not names:
        raise ConfigError(kind, names, "names none")
    for name in names:
        if names.count(name) > 1:
            raise ConfigError(kind, names, f"names {shown(name)} twice")
    return names


def arena_cells(
    duration: float = ARENA_DURATION,
    arms: Sequence[str] | None = None,
    controllers: Sequence[str] | None = None,
    conditions: Sequence[str] | None = None,
    engine: Mapping | None = None,
    gains: Mapping[str, Mapping] | None = None,
) -> list[dict]:
    """The arena's cells (parameter sets of :func:`arena_point`), by arm, then condition,
    then controller; None takes all (:data:`ARMS`, :data:`CONTROLLERS`, :data:`CONDITIONS`;
    an arm may be any robot name or URDF path, :func:`arena_arm`).
    ``engine``: the true plant's engine, MuJoCo integrator and MJCF file of every cell
    (``{"engine": "mujoco", "integrator": "RK4", "mjcf": "arm.xml"}``; none: the arms'
    own, Pinocchio). ``gains``: controller (registry name) -> its gains by dotted name,
    set in each of its cells (a tuned.toml's ``[gains.NAME]`` tables); the others run
    at their defaults. The controllers are not looked up here (the registry says whether
    it has them when a cell runs)."""
    gains = {canonical_name(k): dict(v) for k, v in (gains or {}).items()}
    arms = _names("arms", arms, ARMS)
    for a in arms:
        if a not in ARMS:  # any other arm: loaded here, so an unknown one is refused now
            try:
                arm_spec(a)
            except (DobacError, OSError) as exc:
                raise ConfigError("arms", a, str(exc)) from None
    conditions = [
        _choice("conditions", c, CONDITIONS) for c in _names("conditions", conditions, CONDITIONS)
    ]
    controllers = _names("controllers", controllers, CONTROLLERS)
    cells = [
        {"arm": a, "condition": c, "controller": k, "duration": float(duration), **(engine or {})}
        for a in arms
        for c in conditions
        for k in controllers
    ]
    for cell in cells:
        given = gains.get(ALIASES.get(cell["controller"], cell["controller"]))
        if given:
            cell["gains"] = given
    return cells


def encoder_cells(
    duration: float = ARENA_DURATION,
    controller: str = ENCODER_CONTROLLER,
    counts: Sequence[int] = ENCODER_COUNTS,
    delays: Sequence[int] = ENCODER_DELAYS,
    engine: Mapping | None = None,
) -> list[dict]:
    """The encoder study's cells: ``controller`` on the paper's arm under the realistic
    condition, with the counts per revolution set to each of ``counts``, then the delay
    [ticks] to each of ``delays`` (the other sensor settings the realistic preset's)."""
    base = {
        "arm": ENCODER_ARM,
        "condition": "realistic",
        "controller": controller,
        "duration": float(duration),
        **(engine or {}),
    }
    return [{**base, "sensor": {"counts": int(c)}} for c in counts] + [
        {**base, "sensor": {"delay": int(d)}} for d in delays
    ]
