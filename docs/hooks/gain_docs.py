"""Griffe extension: a gains field's description in the API reference, from its ``gain()``.

Every controller's gains field is made by ``dobac_pin.control.gains.gain(default,
unit=..., meaning=..., rule=...)``, which records what it is for the tuner and the
``--gain`` messages. A field with no attribute docstring of its own gets one written from
those three literals (its meaning, its unit, the rule of its default on an arm), so that
the reference describes every gain from the one place that states it.
"""

import ast

import griffe


def _literal(call: ast.Call, key: str) -> str | None:
    for keyword in call.keywords:
        if keyword.arg == key and isinstance(keyword.value, ast.Constant):
            value = keyword.value.value
            return value if isinstance(value, str) else None
    return None


class GainDocs(griffe.Extension):
    def on_attribute_instance(self, *, node, attr, agent, **kwargs) -> None:
        value = getattr(node, "value", None)
        if attr.docstring is not None or not isinstance(value, ast.Call):
            return
        name = getattr(value.func, "id", getattr(value.func, "attr", None))
        meaning = _literal(value, "meaning") if name == "gain" else None
        if meaning is None:
            return
        unit = _literal(value, "unit") or "-"
        rule = _literal(value, "rule")
        # No "[unit]": Markdown would read it as a reference link.
        text = f"{meaning[0].upper()}{meaning[1:]}" + ("." if unit == "-" else f", in {unit}.")
        if rule:
            text += f" Default on an arm: {rule}."
        attr.docstring = griffe.Docstring(text, parent=attr)
