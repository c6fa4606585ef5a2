"""The joints of an end-effector's fingers, which a tracking run locks by default.

A gripper's fingers are not arm joints: driven by a tracking reference they open and shut
on a sine, and their tiny inertias make a stiff, meaningless part of the run. A joint is
a finger when its name says so (``finger``, ``gripper``, ``jaw``), when it mimics another
(``<mimic>``: a coupled finger), or when it is a prismatic joint at the end of the chain
(no moving joint after it) beside another such joint (a parallel gripper's pair).
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

import pinocchio as pin

FINGER_NAMES = re.compile(r"finger|gripper|jaw", re.IGNORECASE)


def _mimic_joints(xml: str | None) -> set[str]:
    """The names of the URDF's moving joints that mimic another."""
    if not xml:
        return set()
    try:
        root = ET.fromstring(xml)
    except ET.ParseError:
        return set()
    return {
        j.get("name")
        for j in root.iter("joint")
        if j.find("mimic") is not None and j.get("type") != "fixed"
    }


def mimic_joints(source: str | None) -> list[str]:
    """The mimic joints of a URDF (a file path or XML text): the coupled fingers, which the
    URDF check refuses unless locked (none for anything else, an example-robot-data name)."""
    return sorted(_mimic_joints(urdf_text(source)))


def _is_prismatic(model: pin.Model, jid: int) -> bool:
    name = model.joints[jid].shortname()
    return "Prismatic" in name or name in ("JointModelPX", "JointModelPY", "JointModelPZ")


def gripper_joints(model: pin.Model, xml: str | None = None) -> list[str]:
    """The names of the model's finger joints (see the module), in the model's order;
    ``xml``: the URDF text the model was built from, for its ``<mimic>`` tags."""
    mimics = _mimic_joints(xml)
    has_child = {model.parents[j] for j in range(1, model.njoints)}
    prismatic_leaves = [
        j for j in range(1, model.njoints) if j not in has_child and _is_prismatic(model, j)
    ]
    found = []
    for jid in range(1, model.njoints):
        name = model.names[jid]
        if (
            FINGER_NAMES.search(name)
            or name in mimics
            or (jid in prismatic_leaves and len(prismatic_leaves) >= 2)
        ):
            found.append(name)
    if len(found) == model.njoints - 1:  # a hand, not an arm with one: lock nothing
        return []
    return found


def urdf_text(source: str | None) -> str | None:
    """The URDF text of a file path or of XML text itself; None if neither."""
    if source is None:
        return None
    if source.lstrip().startswith("<"):
        return source
    if not source.lower().endswith((".urdf", ".xml")):
        return None
    try:
        with open(source, encoding="utf-8", errors="replace") as f:
            return f.read()
    except OSError:
        return None
