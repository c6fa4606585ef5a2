"""Every field of the configs a user writes is described in the API reference: an
attribute docstring (a string right under the field, which mkdocstrings shows), an entry
of the class's ``Attributes:`` section, or for a gains field its ``gain(meaning=...)``
(which docs/hooks/gain_docs.py turns into its description)."""

from __future__ import annotations

import ast
import inspect
import re

import pytest

from dobac_pin.control import registry
from dobac_pin.control.config import LawConfig, RbfConfig
from dobac_pin.plant.config import Friction, Payload, PlantConfig, SinusoidalDisturbance
from dobac_pin.plant.sensors import SensorConfig
from dobac_pin.sim.loop import SimOptions
from dobac_pin.studies.references import ReferenceSpec
from dobac_pin.studies.spec import ArmSource, RunSpec

CONFIGS = [
    LawConfig,
    RbfConfig,
    Friction,
    SinusoidalDisturbance,
    Payload,
    PlantConfig,
    SensorConfig,
    ArmSource,
    RunSpec,
    ReferenceSpec,
    SimOptions,
    # each gains class once, in the registry's order (the same on every xdist worker)
    *dict.fromkeys(entry.gains for entry in registry.REGISTRY.values()),
]


def _meaning(call: ast.expr) -> str | None:
    """The literal ``meaning=`` of a ``gain(...)`` call, else None."""
    if isinstance(call, ast.Call) and getattr(call.func, "id", None) == "gain":
        for keyword in call.keywords:
            if keyword.arg == "meaning" and isinstance(keyword.value, ast.Constant):
                return keyword.value.value
    return None


def undescribed(source: str) -> list[str]:
    """The fields of the class whose ``source`` is given that nothing describes."""
    node = ast.parse(source).body[0]
    listed = set()
    doc = ast.get_docstring(node) or ""
    if "Attributes:" in doc:
        section = doc.split("Attributes:", 1)[1]
        listed = set(re.findall(r"^\s{4}(\w+):", section, flags=re.MULTILINE))
    missing = []
    for k, st in enumerate(node.body):
        if not (isinstance(st, ast.AnnAssign) and isinstance(st.target, ast.Name)):
            continue
        following = node.body[k + 1] if k + 1 < len(node.body) else None
        documented = isinstance(following, ast.Expr) and isinstance(
            getattr(following, "value", None), ast.Constant
        )
        if not (documented or st.target.id in listed or _meaning(st.value)):
            missing.append(st.target.id)
    return missing


@pytest.mark.parametrize("cls", CONFIGS, ids=lambda c: c.__name__)
def test_every_field_of_a_config_is_described(cls):
    assert undescribed(inspect.getsource(cls)) == []


def test_a_field_without_a_description_is_found():
    source = (
        'class Bare:\n    """A class.\n\n    Attributes:\n        z: listed.\n    """\n\n'
        "    x: int = 0\n    y: int = gain(1, meaning='why', rule='r')\n    z: int = 2\n"
        '    w: int = 3\n    """Described."""\n'
    )
    assert undescribed(source) == ["x"]
