"""Checks that refuse a malformed model instead of simulating another one.

urdfdom drops an inertial it cannot parse (``mass="nan"`` makes the link massless) and
accepts a negative mass, a non-positive-definite inertia, a zero axis, lower > upper
limits; Pinocchio's URDF parser treats a ``<mimic>`` joint as an independent actuated
joint. Each of these silently gives a different robot. So the URDF's XML is read here
(:func:`check_urdf`, before Pinocchio parses it, for a message that names the element)
and the built ``pin.Model`` is checked too (:func:`check_model`: what a model from any
source must satisfy). Every refusal is a :class:`ModelError` naming the link or joint,
the value, and what to do.

Mimic joints are refused unless locked: Pinocchio's forward dynamics (ABA) and M^-1 do
not support its coupled mimic joint, and an independent joint is another robot.
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..exceptions import MAX_NAME_CHARS, ModelError, as_argument, shown

MOVING_TYPES = ("revolute", "continuous", "prismatic", "floating", "planar")
LIMITED_TYPES = ("revolute", "prismatic")  # the joints whose lower/upper limits are used

# Bounds on a URDF's numbers: far beyond any robot (a mining excavator's boom is ~1e5 kg,
# its inertia ~1e6 kg m^2 about its own centre of mass, its reach ~1e1 m), yet small
# enough that M(q), its inverse and the controllers' products stay far from float overflow
# (a link of 1e300 kg gives M ~ 1e300 and NaN at the first tick, or a Q/R of 0.0 when the
# gains are scaled by the inertia).
MAX_MASS = 1e6  # [kg] the largest mass of one link
MAX_INERTIA = 1e6  # [kg m^2] the largest magnitude of one inertia entry (ixx ... izz)
MAX_LENGTH = 1e4  # [m] the largest magnitude of one origin coordinate (xyz)


class MimicJointError(ModelError):
    """The URDF has ``<mimic>`` joints that are not locked: dobac-pin cannot couple them."""

    def __init__(self, name: str, joints: list[tuple[str, str]]) -> None:
        self.name = name
        self.joints = joints  # (mimic joint, the joint it follows)
        mimics = [j for j, _ in joints]
        pairs = ", ".join(f"{shown(j)} mimics {shown(m)}" for j, m in joints[:4])
        more = f" and {len(joints) - 4} more" if len(joints) > 4 else ""
        super().__init__(
            f"{name}: joint {pairs}{more}; dobac-pin cannot simulate a coupled (mimic) joint "
            "and will not move it as an independent actuated joint: lock it at home "
            f"(lock={shown(mimics)}, or --lock {as_argument(','.join(mimics))}), with the joint "
            "it follows if that one should not move either"
        )

    def __reduce__(self):
        return type(self), (self.name, self.joints)


def _numbers(element: ET.Element, attribute: str, default: str) -> list[float] | None:
    """The attribute's whitespace-separated numbers (NaN for a word that is none)."""
    out = []
    for word in element.get(attribute, default).split():
        try:
            out.append(float(word))
        except ValueError:
            out.append(math.nan)
    return out


def _fmt(element: ET.Element, attribute: str) -> str:
    return f'{attribute}="{element.get(attribute)}"'


def _owner(kind: str, name: str | None) -> str:
    return f"{kind} {shown(name)}"


def _origin_problems(parent: ET.Element, owner: str) -> list[str]:
    problems = []
    for origin in parent.findall("origin"):
        for attribute in ("xyz", "rpy"):
            values = _numbers(origin, attribute, "0 0 0")
            if len(values) != 3 or not all(map(math.isfinite, values)):
                problems.append(
                    f"{owner} has origin {_fmt(origin, attribute)}: give 3 finite "
                    "numbers [m or rad]"
                )
            elif attribute == "xyz" and max(map(abs, values)) > MAX_LENGTH:
                problems.append(
                    f"{owner} has origin {_fmt(origin, attribute)}: give "
                    f"coordinates within +-{MAX_LENGTH:g} m"
                )
    return problems


def _moving_links(joints: list[ET.Element]) -> set[str]:
    """The links with a moving joint between them and the root (the others are welded to
    the fixed base: their inertia never enters the dynamics)."""
    parent = {}
    for joint in joints:
        p, c = joint.find("parent"), joint.find("child")
        if p is not None and c is not None:
            parent[c.get("link")] = (p.get("link"), joint.get("type") in MOVING_TYPES)
    moving = set()
    for link in parent:
        seen, node = set(), link
        while node in parent and node not in seen:  # (a cycle is urdfdom's to refuse)
            seen.add(node)
            node, moves = parent[node]
            if moves:
                moving.add(link)
                break
    return moving


def _inertial_problems(link: ET.Element, moves: bool = True) -> list[str]:
    owner = _owner("link", link.get("name"))
    inertial = link.find("inertial")
    if inertial is None:
        return []
    problems = _origin_problems(inertial, f"{owner}'s inertial")
    mass = inertial.find("mass")
    if mass is not None:
        value = _numbers(mass, "value", "nan")
        if len(value) != 1 or not math.isfinite(value[0]) or value[0] < 0:
            dropped = (
                " (urdfdom would drop the inertial and make the link massless)"
                if len(value) != 1 or not math.isfinite(value[0])
                else ""
            )
            problems.append(
                f"{owner} has mass {_fmt(mass, 'value')}: give a finite mass >= 0 [kg]{dropped}"
            )
        elif value[0] > MAX_MASS:
            problems.append(
                f"{owner} has mass {_fmt(mass, 'value')}: give a mass <= "
                f"{MAX_MASS:g} kg (a robot link's, in kg)"
            )
    inertia = inertial.find("inertia")
    if inertia is not None:
        names = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
        values = {n: _numbers(inertia, n, "0") for n in names}
        bad = [n for n, v in values.items() if len(v) != 1 or not math.isfinite(v[0])]
        huge = [n for n, v in values.items() if n not in bad and abs(v[0]) > MAX_INERTIA]
        if bad:
            problems.append(
                f"{owner} has inertia {_fmt(inertia, bad[0])}: give 6 finite numbers [kg m^2]"
            )
        elif huge:
            problems.append(
                f"{owner} has inertia {_fmt(inertia, huge[0])}: give entries "
                f"within +-{MAX_INERTIA:g} kg m^2"
            )
        else:
            (xx,), (xy,), (xz,), (yy,), (yz,), (zz,) = (values[n] for n in names)
            moments = np.linalg.eigvalsh(np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]))
            if moves and moments[0] < -1e-9 * max(1e-12, abs(moments[-1])):
                problems.append(
                    f"{owner} has an inertia tensor that is not positive semi-definite "
                    f"(principal moments {', '.join(f'{m:.3g}' for m in moments)} kg m^2): "
                    "give the tensor of a physical body about its centre of mass"
                )
    return problems


def _joint_problems(joint: ET.Element) -> list[str]:
    owner = _owner("joint", joint.get("name"))
    kind = joint.get("type")
    problems = _origin_problems(joint, owner)
    axis = joint.find("axis")
    if axis is not None and kind in MOVING_TYPES:
        xyz = _numbers(axis, "xyz", "1 0 0")
        if len(xyz) != 3 or not all(map(math.isfinite, xyz)):
            problems.append(f"{owner} has axis {_fmt(axis, 'xyz')}: give 3 finite numbers")
        elif math.hypot(*xyz) < 1e-12:
            problems.append(
                f"{owner} has axis {_fmt(axis, 'xyz')}, of zero length: give the "
                "direction the joint turns or slides about"
            )
    limit = joint.find("limit")
    if limit is not None and kind in MOVING_TYPES:
        values = {}
        for attribute in ("lower", "upper", "effort", "velocity"):
            if limit.get(attribute) is None:
                continue
            number = _numbers(limit, attribute, "")
            if len(number) != 1 or math.isnan(number[0]):
                problems.append(f"{owner} has limit {_fmt(limit, attribute)}: give a number")
                continue
            values[attribute] = number[0]
        for attribute in ("effort", "velocity"):
            if values.get(attribute, 0.0) < 0:
                problems.append(
                    f"{owner} has a negative {attribute} limit "
                    f"({_fmt(limit, attribute)}): give a limit >= 0 "
                    "(0: none)"
                )
        lower, upper = values.get("lower"), values.get("upper")
        if kind in LIMITED_TYPES and lower is not None and upper is not None and lower > upper:
            problems.append(
                f"{owner} has lower > upper limits (lower={lower:g}, "
                f"upper={upper:g}): swap them or correct the one that is "
                "wrong"
            )
    return problems


def urdfdom_complaint(xml: str) -> str | None:
    """The first error urdfdom prints (to file descriptor 2) while Pinocchio builds the
    model from ``xml``, when it still builds one: what it dropped (an inertial, a
    limit...). None if it said nothing, or refused the URDF (the loader says so)."""
    for stream in (sys.__stdout__, sys.__stderr__):
        if stream is not None:
            stream.flush()
    try:
        saved = os.dup(2)
    except OSError:  # no descriptor 2: nothing to read urdfdom's complaints from
        return None
    with tempfile.TemporaryFile() as log:
        os.dup2(log.fileno(), 2)
        try:
            pin.buildModelFromXML(xml)
        except (RuntimeError, ValueError):
            return None
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        log.seek(0)
        text = log.read().decode("utf-8", errors="replace")
    errors = [line.split("Error:", 1)[1].strip() for line in text.splitlines() if "Error:" in line]
    return errors[0] if errors else None


def _refuse(name: str, problems: list[str]) -> None:
    if problems:
        more = f" (and {len(problems) - 1} more problems)" if len(problems) > 1 else ""
        raise ModelError(f"{name}: {problems[0]}{more}")


def check_names(names, label: str) -> None:
    """Refuse (ModelError) a model with a name (a joint's, a link's, a frame's) longer than
    :data:`~dobac_pin.exceptions.MAX_NAME_CHARS`: every table, figure, page and message
    would carry it (a 10 MB joint name printed 125 MB of tables)."""
    for name in names:
        if name is not None and len(name) > MAX_NAME_CHARS:
            raise ModelError(
                f"{shown(label)}: the name {shown(name)} is longer than the {MAX_NAME_CHARS} "
                "characters a joint, link or frame name may have here: shorten it"
            )


MAX_URDF_BYTES = 64 * 2**20  # the largest URDF read: robots' files are kilobytes to a few MB


def check_urdf_size(label: str, size: int) -> None:
    """Refuse a URDF larger than MAX_URDF_BYTES before anything parses it (urdfdom and the
    checks would hold several copies of it, for minutes)."""
    if size > MAX_URDF_BYTES:
        raise ModelError(
            f"{label} is {size / 2**20:.0f} MiB, more than the {MAX_URDF_BYTES / 2**20:.0f} MiB "
            "a URDF may have here: a URDF holds the kinematics and inertias (meshes are "
            "separate files); remove what else it carries"
        )


def check_urdf(
    source: str | os.PathLike | None, lock=(), name: str | None = None, model=None
) -> None:
    """Refuse a URDF (XML text, or the path of an existing file) with a non-finite or
    negative mass, a non-finite inertia or, on a link that moves, one that is not
    positive semi-definite (on a link welded to the base it never enters M), a non-finite
    origin or axis, a zero axis, NaN, negative or crossed limits, or unlocked ``<mimic>``
    joints (:class:`MimicJointError`; with ``model``, only those it has: example-robot-data
    loaders may build fewer joints than their URDF holds). Anything else (an
    example-robot-data name, a missing file) is left to the loader, and text that does not
    parse as XML to urdfdom."""
    if source is None:
        return
    text = os.fspath(source)
    if text.lstrip().startswith("<"):
        check_urdf_size(name or "the URDF text", len(text.encode("utf-8", errors="replace")))
        label, xml = name, text
    elif Path(text).is_file():
        label = name or Path(text).stem
        check_urdf_size(text, Path(text).stat().st_size)
        try:
            xml = Path(text).read_text(encoding="utf-8", errors="replace")
        except OSError:
            return  # the loader says what is wrong with the file
    else:
        return
    try:
        root = ET.fromstring(xml)
    except ET.ParseError:
        return  # not XML: urdfdom's message is the one to give
    label = label or root.get("name") or "urdf"
    check_names((e.get(key) for e in root.iter() for key in ("name", "link", "joint")), label)
    problems = []
    joints = list(root.iter("joint"))
    moving = _moving_links(joints)
    for link in root.iter("link"):
        problems += _inertial_problems(link, link.get("name") in moving)
        for part in (*link.findall("visual"), *link.findall("collision")):
            problems += _origin_problems(part, f"{_owner('link', link.get('name'))}'s {part.tag}")
    for joint in joints:
        problems += _joint_problems(joint)
    _refuse(label, problems)
    complaint = urdfdom_complaint(xml)
    if complaint is not None:
        raise ModelError(
            f"{label}: urdfdom dropped part of the URDF ({complaint}): correct "
            "it, or the model would not be the URDF's"
        )
    locked = set(lock)
    mimics = [
        (j.get("name"), j.find("mimic").get("joint"))
        for j in joints
        if j.find("mimic") is not None
        and j.get("type") != "fixed"
        and j.get("name") not in locked
        and (model is None or model.existJointName(j.get("name")))
    ]
    if mimics:
        raise MimicJointError(label, mimics)


def check_model(model, name: str, lock=(), urdf: str | os.PathLike | None = None) -> None:
    """Refuse a built ``pin.Model`` whose bodies or joints are not finite: masses finite
    and >= 0, centres of mass and rotational inertias finite and positive semi-definite,
    joint placements finite, joint limits not NaN, lower <= upper, effort and velocity
    limits >= 0. ``urdf``: the URDF file it was built from, checked by
    :func:`check_urdf` too (for its mimic joints, which the model no longer shows)."""
    check_urdf(urdf, lock, name, model)
    check_names([*model.names, *(frame.name for frame in model.frames)], name)
    problems = []
    for jid in range(1, model.njoints):
        body, joint = _owner("joint", model.names[jid]), model.joints[jid]
        inertia = model.inertias[jid]
        mass = float(inertia.mass)
        rotational = np.asarray(inertia.inertia, dtype=float)
        if not (math.isfinite(mass) and mass >= 0):
            problems.append(f"the body of {body} has mass {mass:g} kg: give a finite mass >= 0")
        elif not (np.all(np.isfinite(inertia.lever)) and np.all(np.isfinite(rotational))):
            problems.append(f"the body of {body} has a non-finite centre of mass or inertia")
        elif np.linalg.eigvalsh(rotational)[0] < -1e-9 * max(1e-12, np.abs(rotational).max()):
            problems.append(
                f"the body of {body} has a rotational inertia that is not positive semi-definite"
            )
        placement = model.jointPlacements[jid]
        if not (
            np.all(np.isfinite(placement.translation)) and np.all(np.isfinite(placement.rotation))
        ):
            problems.append(f"{body} has a non-finite placement: check its origin")
        q = slice(joint.idx_q, joint.idx_q + joint.nq)
        v = slice(joint.idx_v, joint.idx_v + joint.nv)
        lower, upper = model.lowerPositionLimit[q], model.upperPositionLimit[q]
        if np.any(np.isnan(lower)) or np.any(np.isnan(upper)) or np.any(lower > upper):
            problems.append(
                f"{body} has position limits lower={lower} > upper={upper} or NaN: correct them"
            )
        for label, values in (
            ("effort", model.effortLimit[v]),
            ("velocity", model.velocityLimit[v]),
        ):
            if np.any(np.isnan(values)) or np.any(values < 0):
                problems.append(f"{body} has {label} limit {values}: give a limit >= 0 (0: none)")
    _refuse(name, problems)
