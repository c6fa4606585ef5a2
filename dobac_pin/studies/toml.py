"""Run settings without code: a TOML file that overrides a run specification's dataclasses.

    [simulation]            duration, window, controllers, max_velocity, record_every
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
from pathlib import Path

from ..control.config import RbfConfig
from ..exceptions import ConfigError
from ..plant.config import Friction, Payload, SinusoidalDisturbance
from .references import ReferenceSpec, check_keys
from .spec import RunSpec

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

NESTED = {"actor_rbf": RbfConfig, "critic_rbf": RbfConfig, "friction": Friction,
          "disturbance": SinusoidalDisturbance}  # fmt: skip

def override(obj, table: dict, section: str):
    """A copy of dataclass ``obj`` with the fields named in ``table`` replaced (recursively)."""
    if not isinstance(table, dict):
        raise ConfigError(section, table, "must be a table")
    names = [f.name for f in dataclasses.fields(obj)]
    check_keys(section, table, names)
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
    check_keys(section, table, [f.name for f in dataclasses.fields(cls)])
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


def apply_toml(settings: RunSpec, data: dict) -> RunSpec:
    """Override ``settings`` with a parsed TOML document."""
    check_keys("config", data, ("simulation", "controller", "plant", "reference"))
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
        if "kind" not in table and settings.reference is not None and not isinstance(
            settings.reference, ReferenceSpec
        ):
            raise ConfigError("reference", table, "replaces the study's own reference: say which "
                              "(kind = 'sine', 'minjerk' or 'csv') with all its parameters")  # fmt: skip
        kind = table.pop("kind", "sine")
        changes["reference"] = ReferenceSpec(kind, table)
    if "simulation" in data:
        sim = data["simulation"]
        check_keys("simulation", sim, ("duration", "window", "controllers", "max_velocity",
                                       "record_every"))
        for key, value in sim.items():
            changes[key] = tuple(value) if isinstance(value, list) else value
        if isinstance(changes.get("controllers"), str):
            changes["controllers"] = (changes["controllers"],)
        if "duration" in sim:
            duration = changes.pop("duration")
            window = changes.pop("window", None)
            try:
                settings = settings.with_duration(duration, window)
            except TypeError as exc:
                raise ConfigError("simulation.duration", duration, str(exc)) from None
    try:
        return settings.replace(**changes)
    except TypeError as exc:
        raise ConfigError("config", data, str(exc)) from None
