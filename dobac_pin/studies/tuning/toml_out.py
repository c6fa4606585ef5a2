"""``tuned.toml``: each controller's best gains as ``[gains.NAME]`` tables, with the run
settings they were tuned under, in the form ``simulate --config``, ``sweep --config`` and
``arena --gains`` read."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence

from ..references import ReferenceSpec
from ..spec import RunSpec
from ..toml import gains_toml, toml_value


def _table(name: str, values: Mapping) -> list[str]:
    lines = [f"[{name}]"]
    nested: dict[str, dict] = {}
    for key, value in values.items():
        head, _, rest = key.partition(".")
        if rest:
            nested.setdefault(head, {})[rest] = value
        else:
            lines.append(f"{key} = {toml_value(value)}")
    for head, inner in nested.items():
        lines += ["", *_table(f"{name}.{head}", inner)]
    return lines


def _simulation(spec: RunSpec, controllers: Sequence[str]) -> dict:
    table = {
        "duration": float(spec.duration),
        "window": float(spec.metric_window),
        "controllers": list(controllers),
        "engine": spec.engine,
    }
    if spec.engine == "mujoco":
        table["mujoco_integrator"] = spec.mujoco_integrator
        if spec.mujoco_model is not None:
            table["mujoco_model"] = spec.mujoco_model
    return table


def tuned_toml(spec: RunSpec, controllers: Sequence[str], header: str) -> str:
    """The text of tuned.toml: ``header`` (comment lines), then every setting of ``spec``
    a run of it depends on besides the arm's defaults: ``[simulation]`` (duration, metric
    window, controllers, engine), ``[law]`` (k1, k2, dt, torque limits), ``[reference]``
    (a reference by kind), ``[sensor]`` and ``[model_error]`` where there are any, the
    payloads (``[[plant.payloads]]``), and the ``[gains.NAME]`` tables of ``controllers``,
    every gain of each as ``spec`` holds them (:func:`dobac_pin.studies.toml.gains_toml`)."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    lines += ["", *_table("simulation", _simulation(spec, controllers))]
    lines += ["", *_table("law", dataclasses.asdict(spec.law))]
    if isinstance(spec.reference, ReferenceSpec):
        lines += ["", *_table("reference", {"kind": spec.reference.kind, **spec.reference.params})]
    if spec.sensor is not None:
        lines += ["", *_table("sensor", dataclasses.asdict(spec.sensor))]
    if spec.model_error is not None:
        lines += ["", *_table("model_error", dataclasses.asdict(spec.model_error))]
    for payload in spec.plant.payloads:
        rows = _table("plant.payloads", dataclasses.asdict(payload))
        lines += ["", f"[{rows[0]}]", *rows[1:]]  # an array of tables: [[plant.payloads]]
    return "\n".join(lines) + "\n\n" + gains_toml(spec, names=list(controllers))
