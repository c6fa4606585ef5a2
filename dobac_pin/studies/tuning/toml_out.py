"""``tuned.toml``: each controller's best gains as ``[gains.NAME]`` tables, with the run
settings they were tuned under, in the form ``simulate --config``, ``sweep --config`` and
``arena --gains`` read."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence

from ..spec import RunSpec
from ..toml import gains_toml


def value_text(value) -> str:
    """A TOML value: a boolean, an integer, a float (always with a point or exponent), a
    string, or an array of them."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            return "inf" if value > 0 else ("-inf" if value < 0 else "nan")
        text = repr(value)
        return text if any(c in text for c in ".en") else text + ".0"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(value_text(v) for v in value) + "]"
    raise TypeError(f"no TOML form for {value!r}")


def _table(name: str, values: Mapping) -> list[str]:
    lines = [f"[{name}]"]
    nested: dict[str, dict] = {}
    for key, value in values.items():
        head, _, rest = key.partition(".")
        if rest:
            nested.setdefault(head, {})[rest] = value
        else:
            lines.append(f"{key} = {value_text(value)}")
    for head, inner in nested.items():
        lines += ["", *_table(f"{name}.{head}", inner)]
    return lines


def tuned_toml(spec: RunSpec, controllers: Sequence[str], header: str) -> str:
    """The text of tuned.toml: ``header`` (comment lines), ``[simulation]`` (the duration,
    the metric window and the controllers), ``[sensor]`` (the sensor model the gains
    were tuned under, if any) and the ``[gains.NAME]`` tables of ``controllers``, every
    gain of each as ``spec`` holds them (:func:`dobac_pin.studies.toml.gains_toml`)."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    lines += ["", "[simulation]"]
    lines.append(f"duration = {value_text(float(spec.duration))}")
    lines.append(f"window = {value_text(float(spec.metric_window))}")
    lines.append(f"controllers = {value_text(list(controllers))}")
    if spec.sensor is not None:
        lines += ["", *_table("sensor", dataclasses.asdict(spec.sensor))]
    return "\n".join(lines) + "\n\n" + gains_toml(spec, names=list(controllers))
