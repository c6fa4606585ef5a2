"""Run settings without code: a TOML file that overrides a preset's dataclasses.

    [simulation]            duration, window, controllers, max_velocity
    [controller]            any DobacConfig field; [controller.actor_rbf] / [controller.critic_rbf]
    [plant]                 integrator, substeps, torque_limits
    [plant.friction]        viscous, coulomb, smoothing
    [plant.disturbance]     amplitude, omega, phase, offset
    [[plant.payloads]]      mass, frame, offset, inertia
    [reference]             kind = "sine" | "minjerk" | "csv", and that kind's parameters

Every key is checked: an unknown one raises ConfigError naming the valid keys.
"""

from __future__ import annotations

import dataclasses
import sys
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from .arm import Arm
from .config import DobacConfig, RbfConfig, _check_positive
from .defaults import (
    TorqueLimitWarning,
    controller_for_arm,
    joints_over_effort,
    minjerk_for_arm,
    plant_for_arm,
    sine_for_arm,
)
from .exceptions import ConfigError
from .plant import Friction, Payload, PlantConfig, SinusoidalDisturbance
from .presets import Study, paper_payload, paper_simulation
from .reference import Reference, SampledReference

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

NESTED = {"actor_rbf": RbfConfig, "critic_rbf": RbfConfig, "friction": Friction,
          "disturbance": SinusoidalDisturbance}  # fmt: skip
REFERENCE_KEYS = {
    "sine": ("amplitude", "omega", "spread", "margin", "ramp_time"),
    "minjerk": ("amplitude", "segment_time", "margin", "waypoints"),
    "csv": ("file",),
}


@dataclass(frozen=True)
class ReferenceSpec:
    """Which reference to build for the arm, and its parameters."""

    kind: str = "sine"
    params: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.kind not in REFERENCE_KEYS:
            raise ConfigError(
                "reference.kind", self.kind, f"must be one of {', '.join(REFERENCE_KEYS)}"
            )
        _check_keys("reference", self.params, REFERENCE_KEYS[self.kind])
        if self.kind == "csv" and not isinstance(self.params.get("file"), str):
            raise ConfigError("reference.file", self.params.get("file"), "must name a CSV file")

    def build(self, arm: Arm) -> Reference:
        try:
            return self._build(arm)
        except (TypeError, ValueError) as exc:
            if isinstance(exc, ConfigError):
                raise
            raise ConfigError(f"reference ({self.kind})", self.params, str(exc)) from None

    def _build(self, arm: Arm) -> Reference:
        p = dict(self.params)
        if self.kind == "sine":
            return sine_for_arm(arm, **p)
        if self.kind == "minjerk":
            waypoints = p.pop("waypoints", None)
            if waypoints is not None:
                from .reference import MinimumJerk

                return MinimumJerk(tuple(map(tuple, waypoints)), p.get("segment_time", 2.0))
            return minjerk_for_arm(arm, **p)
        ref = SampledReference.from_csv(p["file"], offset=arm.angles(arm.q_home))
        if ref.nv != arm.nv:
            raise ConfigError(
                "reference", p["file"], f"has {ref.nv} joint columns, the arm has {arm.nv}"
            )
        return ref


@dataclass(frozen=True)
class RunSettings:
    """Everything a ``dobac-pin simulate`` run needs besides the arm."""

    controller: DobacConfig
    plant: PlantConfig
    reference: ReferenceSpec | None = None  # None: the study's own reference
    duration: float = 20.0  # [s]
    window: float | None = None  # [s]; None: the second half of the run
    controllers: tuple[str, ...] = ("dobac", "ac", "pd", "oracle")
    max_velocity: float = 1e3
    study: Study | None = None  # the paper study this came from, if any

    def __post_init__(self) -> None:
        _check_positive("duration", self.duration)
        _check_positive("max_velocity", self.max_velocity)
        if isinstance(self.controllers, str) or not all(
            isinstance(c, str) for c in self.controllers
        ):
            raise ConfigError("controllers", self.controllers, "must be a list of names")
        if self.window is not None:
            _check_positive("window", self.window)
            if self.window > self.duration:
                raise ConfigError(
                    "window", self.window, f"is longer than the run ({self.duration:g} s)"
                )
        if self.duration < self.controller.dt:
            raise ConfigError(
                "duration", self.duration, f"is shorter than dt ({self.controller.dt} s)"
            )

    @property
    def metric_window(self) -> float:
        return self.window if self.window is not None else self.duration / 2

    def build_reference(self, arm: Arm) -> Reference:
        if self.reference is None:
            if self.study is None:
                return sine_for_arm(arm)
            return self.study.reference
        return self.reference.build(arm)

    def replace(self, **changes) -> RunSettings:
        return dataclasses.replace(self, **changes)


def defaults_for(arm: Arm) -> RunSettings:
    """The paper's study for a shipped paper arm, else defaults derived from the arm."""
    if arm.name == "two_link_planar":
        study = paper_simulation()
    elif arm.name == "single_link":
        study = paper_payload()
    else:
        over = joints_over_effort(arm)
        if over:
            name, g, effort = over[0]
            warnings.warn(
                f"{arm.name} cannot hold its home configuration within the URDF's effort "
                f"limits (joint {name!r} needs {g:.3g} N m against {effort:.3g} N m"
                + (f", and {len(over) - 1} more" if len(over) > 1 else "")
                + "): torque limits are off for this run; give another q_home to keep them",
                TorqueLimitWarning, stacklevel=2,
            )  # fmt: skip
        limits = not over
        return RunSettings(controller_for_arm(arm, torque_limits=limits),
                           plant_for_arm(arm, torque_limits=limits))  # fmt: skip
    return RunSettings(study.controller, dataclasses.replace(study.plant, torque_limits=True),
                       duration=study.duration, window=study.window, study=study)  # fmt: skip


def _check_keys(section: str, table: dict, valid) -> None:
    for key in table:
        if key not in valid:
            raise ConfigError(
                f"{section}.{key}", table[key], f"unknown key (valid: {', '.join(sorted(valid))})"
            )


def override(obj, table: dict, section: str):
    """A copy of dataclass ``obj`` with the fields named in ``table`` replaced (recursively)."""
    if not isinstance(table, dict):
        raise ConfigError(section, table, "must be a table")
    names = [f.name for f in dataclasses.fields(obj)]
    _check_keys(section, table, names)
    changes = {}
    for key, value in table.items():
        current = getattr(obj, key)
        if key == "payloads":
            if not isinstance(value, list):
                raise ConfigError(f"{section}.payloads", value, "must be an array of tables")
            changes[key] = tuple(_build(Payload, v, f"{section}.payloads") for v in value)
        elif key in NESTED and isinstance(value, dict):
            base = current if current is not None else NESTED[key]()
            changes[key] = override(base, value, f"{section}.{key}")
        elif isinstance(value, list):
            changes[key] = tuple(value)
        else:
            changes[key] = value
    try:
        return dataclasses.replace(obj, **changes)
    except TypeError as exc:
        raise ConfigError(section, table, str(exc)) from exc


def _build(cls, table, section):
    if not isinstance(table, dict):
        raise ConfigError(section, table, "must be a table")
    _check_keys(section, table, [f.name for f in dataclasses.fields(cls)])
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in table.items()}
    try:
        return cls(**values)
    except TypeError as exc:
        raise ConfigError(section, table, str(exc)) from exc


def load_toml(path: str | Path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise ConfigError("config", str(path), "no such file")
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError("config", str(path), f"is not valid TOML: {exc}") from exc
    except OSError as exc:
        raise ConfigError("config", str(path), f"cannot be read: {exc.strerror}") from exc


def apply_toml(settings: RunSettings, data: dict) -> RunSettings:
    """Override ``settings`` with a parsed TOML document."""
    _check_keys("config", data, ("simulation", "controller", "plant", "reference"))
    for section, table in data.items():
        if not isinstance(table, dict):
            raise ConfigError(section, table, "must be a table ([section])")
    changes: dict = {}
    if "controller" in data:
        changes["controller"] = override(settings.controller, data["controller"], "controller")
    if "plant" in data:
        changes["plant"] = override(settings.plant, data["plant"], "plant")
    if "reference" in data:
        table = dict(data["reference"])
        kind = table.pop("kind", "sine")
        changes["reference"] = ReferenceSpec(kind, table)
    if "simulation" in data:
        sim = data["simulation"]
        _check_keys("simulation", sim, ("duration", "window", "controllers", "max_velocity"))
        for key, value in sim.items():
            changes[key] = tuple(value) if isinstance(value, list) else value
        if isinstance(changes.get("controllers"), str):
            changes["controllers"] = (changes["controllers"],)
        if "duration" in sim and "window" not in sim:
            changes["window"] = None  # the second half of the new duration
    try:
        return settings.replace(**changes)
    except TypeError as exc:
        raise ConfigError("config", data, str(exc)) from None
