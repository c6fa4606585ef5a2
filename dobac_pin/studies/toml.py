"""Run settings without code: a TOML file that overrides a run specification's dataclasses.

    [simulation]            duration, window, controllers, max_velocity, record_every,
                            engine ("pinocchio" | "mujoco"), mujoco_integrator,
                            mujoco_model (an MJCF file; implies engine = "mujoco")
    [law]                   k1, k2, dt, torque_limits (the law every controller runs)
    [gains.NAME]            controller NAME's gains (docs/controllers.md), e.g.
                            [gains.adrc] bandwidth = 320; [gains.dobac.actor_rbf] n_nodes = 50
    [plant]                 integrator, substeps, torque_limits
    [plant.friction]        viscous, coulomb, smoothing
    [plant.disturbance]     amplitude, omega, phase, offset
    [[plant.payloads]]      mass, frame, offset, inertia
    [reference]             kind = "sine" | "minjerk" | "csv", and that kind's parameters
    [arm]                   q_home = "mid" or one number per joint (tangent order)
    [sensor]                preset = "realistic", and/or any SensorConfig field
    [model_error]           relative, seed (NominalError)

Every key is checked: an unknown one raises ConfigError naming the valid keys (an
unknown controller or gain under ``[gains]``: ControllerNotFound or GainNotFound, with
did-you-mean), and every value's type is the field's (a boolean is true/false, never
"no"; an integer is not 1.5). :func:`gains_toml` writes gains as ``[gains.NAME]``
tables this reads back.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections.abc import Mapping
from pathlib import Path

from ..control.gains import Gains, flatten, gain_names, gain_values
from ..control.registry import REGISTRY, canonical_name
from ..exceptions import ConfigError, GainNotFound
from ..model.perturb import NominalError
from ..plant.config import Friction, Payload, SinusoidalDisturbance
from ..plant.sensors import SensorConfig
from .references import REFERENCE_KEYS, ReferenceSpec, check_keys
from .spec import RunSpec
from .toml_bounds import check_toml_text, check_toml_values

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

NESTED = {
    "friction": Friction,
    "disturbance": SinusoidalDisturbance,
}


def _plain(x) -> bool:
    """A TOML number (not a boolean)."""
    return isinstance(x, int | float) and not isinstance(x, bool)


def check_type(key: str, value, current) -> None:
    """Refuse a TOML value whose type is not the field's (judged by its current value):
    a boolean for a boolean, an integer for an integer, a number for a float, a string
    for a string, an array for a tuple, a table for a nested setting. A field whose
    current value is None takes what its dataclass validates."""
    if current is None:
        return
    if isinstance(current, bool):
        ok, kind = isinstance(value, bool), "true or false"
    elif isinstance(current, int):
        ok, kind = _plain(value) and isinstance(value, int), "an integer"
    elif isinstance(current, float):
        ok, kind = _plain(value), "a number"
    elif isinstance(current, str):
        ok, kind = isinstance(value, str), "a string"
    elif isinstance(current, tuple):
        kind = "an array (or one number for every joint)"
        ok = _plain(value) or (
            isinstance(value, list) and all(_plain(x) or isinstance(x, str | dict) for x in value)
        )
    elif dataclasses.is_dataclass(current):
        ok, kind = isinstance(value, dict), "a table"
    else:
        return
    if not ok:
        raise ConfigError(key, value, f"must be {kind} (a TOML {type(value).__name__} was given)")
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(key, value, "must be a finite number")


def check_arm_table(table) -> dict:
    """The ``[arm]`` table: ``q_home`` ("mid" or one number per joint)."""
    if not isinstance(table, dict):
        raise ConfigError("arm", table, "must be a table ([arm])")
    check_keys("arm", table, ("q_home",))
    value = table.get("q_home")
    numbers = isinstance(value, list) and value and all(map(_plain, value))
    if value is not None and not (value == "mid" or numbers):
        raise ConfigError("arm.q_home", value, 'must be "mid" or one number per joint (an array)')
    return table


def override(obj, table: dict, section: str):
    """A copy of dataclass ``obj`` with the fields named in ``table`` replaced (recursively)."""
    if not isinstance(table, dict):
        raise ConfigError(section, table, "must be a table")
    names = [f.name for f in dataclasses.fields(obj)]
    check_keys(section, table, names)
    changes = {}
    for key, value in table.items():
        current = getattr(obj, key)
        check_type(f"{section}.{key}", value, current)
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
    defaults = {
        f.name: f.default for f in dataclasses.fields(cls) if f.default is not dataclasses.MISSING
    }
    for key, value in table.items():
        check_type(f"{section}.{key}", value, defaults.get(key))
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in table.items()}
    try:
        return cls(**values)
    except TypeError as exc:
        raise ConfigError(section, table, str(exc)) from exc


SENSOR_PRESETS = {"realistic": SensorConfig.realistic}


def sensor_table(current: SensorConfig | None, table) -> SensorConfig:
    """The ``[sensor]`` table over the specification's sensor model: ``preset =
    "realistic"`` starts from :meth:`SensorConfig.realistic`, else from the current one
    (or a plain SensorConfig()); the other keys set its fields."""
    if not isinstance(table, dict):
        raise ConfigError("sensor", table, "must be a table ([sensor])")
    table = dict(table)
    preset = table.pop("preset", None)
    if preset is not None:
        if preset not in SENSOR_PRESETS:
            raise ConfigError(
                "sensor.preset", preset, f"must be one of {', '.join(map(repr, SENSOR_PRESETS))}"
            )
        current = SENSOR_PRESETS[preset]()
    base = current if current is not None else SensorConfig()
    return within("sensor", lambda: override(base, table, "sensor"))


def within(section: str, build):
    """``build()``, a ConfigError it raises named within ``section`` (a dataclass's own
    check names its field alone: ``delay``, not ``sensor.delay``)."""
    try:
        return build()
    except ConfigError as exc:
        if exc.field.startswith(section):
            raise
        raise ConfigError(f"{section}.{exc.field}", exc.value, exc.requirement) from None


def load_toml(path: str | Path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise ConfigError("config", str(path), "no such file")
    try:
        text = check_toml_text(str(path), path.stat().st_size, path.read_text)  # bounds first
        data = tomllib.loads(text)
        check_toml_values(data)
        return data
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError("config", str(path), f"is not valid TOML: {exc}") from exc
    except OSError as exc:
        raise ConfigError("config", str(path), f"cannot be read: {exc.strerror}") from exc


def gains_table(settings: RunSpec, table) -> RunSpec:
    """The ``[gains]`` table over the specification's gains: ``[gains.NAME]`` per
    controller (canonical or alias), every key a gain of its class (nested tables for an
    RBF layer), each value of the gain's type."""
    if not isinstance(table, dict):
        raise ConfigError("gains", table, "must be a table of controllers ([gains.NAME])")
    for name, sub in table.items():
        canonical = canonical_name(name)
        if not isinstance(sub, dict):
            raise ConfigError(f"gains.{name}", sub, "must be a table ([gains.NAME])")
        cls = REGISTRY[canonical].gains
        given = settings.gains.get(canonical) or cls()
        layers = {f.name: getattr(given, f.name) for f in dataclasses.fields(given)}
        layers = {k: v for k, v in layers.items() if isinstance(v, Gains)}  # RBF layers
        valid = (*gain_names(cls), *layers)
        current = {**gain_values(given), **layers}
        changes: dict = {}
        for key, value in flatten(sub).items():
            if key not in valid:
                names = gain_names(cls)
                raise GainNotFound(f"gains.{name}.{key}", [f"gains.{name}.{v}" for v in names])
            check_type(f"gains.{name}.{key}", value, current.get(key))
            changes[f"{canonical}.{key}"] = tuple(value) if isinstance(value, list) else value
        try:
            settings = settings.with_gains(changes)
        except ConfigError as exc:  # named as the file names it: gains.dobac.ka3
            if not exc.field.startswith(f"{canonical}."):
                raise
            field = f"gains.{name}.{exc.field.partition('.')[2]}"
            raise ConfigError(field, exc.value, exc.requirement) from None
    return settings


def toml_value(value) -> str:
    """A TOML value: a boolean, an integer, a float (always with a point or an exponent, or
    inf / nan), a string, or an array of them."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            return "inf" if value > 0 else ("-inf" if value < 0 else "nan")
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, tuple | list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    raise ConfigError("config", value, "has no TOML form")


def gains_toml(gains: RunSpec | Mapping[str, Gains], names=None) -> str:
    """Gains as the ``[gains.NAME]`` tables :func:`apply_toml` (``simulate --config``)
    reads back: a specification's ``gains`` (or a mapping of controller names to gains),
    every gain of each controller written out (an RBF layer as its own sub-table);
    ``names`` limits it to those controllers."""
    mapping = gains.gains if isinstance(gains, RunSpec) else gains
    lines: list[str] = []
    for name, value in mapping.items():
        canonical = canonical_name(name)
        if names is not None and canonical not in {canonical_name(n) for n in names}:
            continue
        if not isinstance(value, Gains):
            raise ConfigError(f"gains.{name}", value, "must be a controller's gains")
        tables: dict[str, list[str]] = {"": []}
        for dotted, v in gain_values(value).items():
            if dotted in REGISTRY[canonical].unused:
                continue  # (setting it is refused: the controller never reads it)
            head, _, key = dotted.rpartition(".")
            tables.setdefault(head, []).append(f"{key} = {toml_value(v)}")
        for head, rows in tables.items():
            if head == "" and not rows and len(tables) > 1:
                continue
            lines.append(f"[gains.{canonical}{'.' + head if head else ''}]")
            lines.extend(rows)
            lines.append("")
    return "\n".join(lines)


def apply_toml(
    settings: RunSpec,
    data: dict,
    duration: float | None = None,
    window: float | None = None,
) -> RunSpec:
    """Override ``settings`` with a parsed TOML document. ``duration`` and ``window``, if
    given (the command line's), win over the file's ``[simulation]`` ones; every change is
    checked together, so a ``[law] dt`` is held to the duration the run will have."""
    if "controller" in data:
        raise ConfigError(
            "config.controller",
            data["controller"],
            "is no longer a section: the law's k1, k2, dt and torque_limits are under "
            "[law], each controller's gains under [gains.NAME] (docs/cli.md)",
        )
    check_keys(
        "config",
        data,
        ("simulation", "law", "gains", "plant", "reference", "arm", "sensor", "model_error"),
    )
    for section, table in data.items():
        if not isinstance(table, dict):
            raise ConfigError(section, table, "must be a table ([section])")
    changes: dict = {}
    if "arm" in data and "q_home" in check_arm_table(data["arm"]):
        if settings.arm is None:
            raise ConfigError(
                "arm.q_home",
                data["arm"]["q_home"],
                "the run specification names no arm to give it to",
            )
        q = data["arm"]["q_home"]
        changes["arm"] = dataclasses.replace(settings.arm, q_home=q if q == "mid" else tuple(q))
    if "law" in data:
        changes["law"] = override(settings.law, data["law"], "law")
    if "plant" in data:
        changes["plant"] = override(settings.plant, data["plant"], "plant")
    if "sensor" in data:
        changes["sensor"] = sensor_table(settings.sensor, data["sensor"])
    if "model_error" in data:
        base = settings.model_error or NominalError()
        changes["model_error"] = within(
            "model_error", lambda: override(base, data["model_error"], "model_error")
        )
    if "reference" in data:
        table = dict(data["reference"])
        if (
            "kind" not in table
            and settings.reference is not None
            and not isinstance(settings.reference, ReferenceSpec)
        ):
            raise ConfigError(
                "reference",
                table,
                "replaces the study's own reference: say which "
                f"(kind = {' | '.join(map(repr, REFERENCE_KEYS))}) with all its parameters",
            )
        kind = table.pop("kind", "sine")
        changes["reference"] = ReferenceSpec(kind, table)
    if "simulation" in data:
        sim = data["simulation"]
        check_keys(
            "simulation",
            sim,
            (
                "duration",
                "window",
                "controllers",
                "max_velocity",
                "record_every",
                "engine",
                "mujoco_integrator",
                "mujoco_model",
            ),
        )
        if "mujoco_model" in sim and "engine" not in sim:
            changes["engine"] = "mujoco"
        for key, value in sim.items():
            if key == "controllers":
                names = value if isinstance(value, list) else [value]
                ok = isinstance(value, list | str) and all(isinstance(x, str) and x for x in names)
                if not ok:
                    raise ConfigError(
                        "simulation.controllers",
                        value,
                        "must be a non-empty array of controller names",
                    )
            elif key == "window" and value is not None:
                check_type("simulation.window", value, 0.0)
            else:
                check_type(f"simulation.{key}", value, getattr(settings, key))
            changes[key] = tuple(value) if isinstance(value, list) else value
        if isinstance(changes.get("controllers"), str):
            changes["controllers"] = (changes["controllers"],)
        if duration is None and "duration" in sim:
            duration, window = changes.pop("duration"), changes.pop("window", None)
        elif duration is not None:
            changes.pop("duration", None)
            file_window = changes.pop("window", None)
            window = window if window is not None else file_window
    if duration is not None:
        changes.update(settings.duration_changes(duration, window))
    try:
        settings = settings.replace(**changes)
    except TypeError as exc:
        raise ConfigError("config", data, str(exc)) from None
    return gains_table(settings, data["gains"]) if "gains" in data else settings
