"""The MuJoCo model of the true arm, from its URDF or an MJCF file, compiled once
(:func:`build_model`): every setting and why is in :mod:`dobac_pin.plant.mujoco_plant`'s
docstring and docs/engines.md."""

from __future__ import annotations

import os

import mujoco
import numpy as np
import pinocchio as pin

from ..exceptions import ConfigError, ModelError
from ..model.arm import Arm
from .config import PlantConfig
from .engine_choice import MUJOCO_INTEGRATORS
from .mjcf_files import check_mjcf_files
from .mujoco_callback import compiling
from .mujoco_layout import joint_kind
from .unknowns import E_LIMIT, E_VISCOUS

# MuJoCo's integrators by their MJCF names (engines.MUJOCO_INTEGRATORS).
INTEGRATORS = {
    name: getattr(mujoco.mjtIntegrator, f"mjINT_{name.upper()}") for name in MUJOCO_INTEGRATORS
}
# The largest relative difference between MuJoCo's and Pinocchio's mass matrix and bias
# forces on the plant's model (at a test state) for the two to be the same arm: measured
# ~1e-15 on the shipped arms, UR5 and Panda; a URDF MuJoCo compiles into another arm
# (inertias from meshes, a joint it reads otherwise) is off by far more.
SAME_ARM_TOLERANCE = 1e-8
# An MJCF model whose M(q) or bias forces differ from the Pinocchio model's by more than this
# (relative) is warned about: another arm than the controller's nominal one, as intended or
# not (a MuJoCo file of the same URDF is ~1e-15 off).
GAP_WARNING = 1e-6
GAP_STATES = 5  # the random states at which an MJCF model's gap is measured


class MujocoModelError(ConfigError, ModelError):
    """An arm the MuJoCo plant cannot build: a bad setting (ConfigError) about the model
    (ModelError), naming the joint or the reason."""


class MujocoModelGapWarning(UserWarning):
    """An MJCF plant's mass matrix or bias forces differ from the arm's Pinocchio model
    (the controller's nominal one) by more than :data:`GAP_WARNING`, relative."""


def _quat(rotation: np.ndarray) -> np.ndarray:
    """MuJoCo's (w, x, y, z) of a rotation matrix."""
    x, y, z, w = pin.Quaternion(rotation).coeffs()
    return np.array([w, x, y, z])


def _error_text(exc: Exception) -> str:
    """MuJoCo's error message on one line (its second line names the element)."""
    return "; ".join(line.strip() for line in str(exc).splitlines() if line.strip())


def _mujoco_type(kind: str):
    return mujoco.mjtJoint.mjJNT_SLIDE if kind == "slide" else mujoco.mjtJoint.mjJNT_HINGE


def _parse(arm: Arm, notes: list[str]) -> mujoco.MjSpec:
    if arm.urdf is None:
        raise MujocoModelError(
            "engine",
            "mujoco",
            f"needs the URDF file of {arm.name} (it "
            "was loaded from a string or built in Python): load it from a "
            "file",
        )
    try:
        with compiling(notes):
            return mujoco.MjSpec.from_file(str(arm.urdf))
    except ValueError as exc:
        raise MujocoModelError(
            "engine", "mujoco", f"MuJoCo cannot parse {arm.urdf}: {_error_text(exc)}"
        ) from None


def _lock(spec: mujoco.MjSpec, arm: Arm, names: set[str]) -> None:
    """Delete the MuJoCo joints ``names`` (the arm's, locked at load), welding each one's
    child link where Pinocchio's reduced model has it, and the equalities (URDF mimic
    relations) that name them."""
    model = arm.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, arm.q_home)
    gone = set()
    for joint in list(spec.joints):
        if joint.name not in names:
            continue
        body = joint.parent
        if body.frame is not None or len(body.joints) > 1:
            raise MujocoModelError(
                f"joint {joint.name!r}",
                "locked",
                f"its body {body.name!r} "
                "is placed in a <frame> or has other joints: weld it in the "
                "MJCF itself",
            )
        parent = body.parent
        for link in (body.name, parent.name):
            if not model.existFrame(link):
                raise MujocoModelError(
                    f"joint {joint.name!r}",
                    "locked",
                    f"link {link!r} is not a frame of {arm.name}'s Pinocchio model",
                )
        placement = (
            data.oMf[_link_frame(model, parent.name)].inverse()
            * data.oMf[_link_frame(model, body.name)]
        )
        gone.add(joint.name)
        spec.delete(joint)
        _place(body, placement.translation, _quat(placement.rotation))
    for eq in list(spec.equalities):
        if eq.name1 in gone or eq.name2 in gone:
            spec.delete(eq)


def _link_frame(model: pin.Model, name: str) -> int:
    """The frame of link ``name``: its BODY frame where a locked joint's frame (or another)
    has the same name, as a gripper's stator may once its joint is locked."""
    if model.existFrame(name, pin.FrameType.BODY):
        return model.getFrameId(name, pin.FrameType.BODY)
    return model.getFrameId(name)


def _joints(names: list[str]) -> str:
    return ("joint " if len(names) == 1 else "joints ") + ", ".join(map(repr, names))


def _check_joints(spec: mujoco.MjSpec, arm: Arm, source: str) -> None:
    """Every joint of the arm is a MuJoCo joint of the same kind in ``source`` (what the
    model was compiled from, for the message), and no other."""
    model = arm.model
    joints = {j.name: j for j in spec.joints}
    missing = [
        model.names[jid] for jid in range(1, model.njoints) if model.names[jid] not in joints
    ]
    if missing:
        are = "is not a joint" if len(missing) == 1 else "are not joints"
        raise MujocoModelError(
            _joints(missing),
            arm.name,
            f"{are} of {source} (its joints: {', '.join(joints) or 'none'})",
        )
    for jid in range(1, model.njoints):
        name = model.names[jid]
        kind = joint_kind(model.joints[jid].shortname())
        if not kind:
            raise MujocoModelError(
                f"joint {name!r}",
                model.joints[jid].shortname(),
                "has no MuJoCo counterpart in the plant (revolute, "
                "continuous and prismatic joints only)",
            )
        if joints[name].type != _mujoco_type(kind):
            raise MujocoModelError(
                f"joint {name!r}",
                str(joints[name].type),
                f"MuJoCo reads a {joints[name].type.name} joint where Pinocchio has a {kind} one",
            )
    extra = sorted(set(joints) - set(model.names[1:]))
    if extra:
        raise MujocoModelError(
            _joints(extra),
            arm.name,
            f"{source} has MuJoCo joints the arm "
            "does not have (mimic or locked otherwise?): lock them by "
            "name",
        )


def _place(body, pos, quat) -> None:
    """A body's placement on its parent, as a quaternion (whatever orientation the file
    gave it: MuJoCo's compiler would otherwise prefer that one)."""
    body.pos = pos
    body.quat = quat
    body.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT


def _add_payloads(spec: mujoco.MjSpec, arm: Arm, config: PlantConfig) -> None:
    """Each payload a body welded to the body of the joint that carries its frame, at the
    frame's placement on that joint, as attach_payload puts it on Pinocchio's model."""
    model = arm.model
    for k, payload in enumerate(config.payloads):
        frame = model.frames[arm.frame_id(payload.frame)]
        if frame.parentJoint == 0:
            parent = spec.worldbody
        else:
            parent = spec.joint(model.names[frame.parentJoint]).parent
        _payload_body(
            parent, k, payload, frame.placement.translation, _quat(frame.placement.rotation)
        )


def _add_mjcf_payloads(spec: mujoco.MjSpec, config: PlantConfig, path: str) -> None:
    """Each payload a body welded to the MJCF's body named as its frame (at the body's
    origin), or to the parent body of the site named so (at the site's placement): the
    MJCF's own geometry, not the Pinocchio frame's."""
    for k, payload in enumerate(config.payloads):
        body, site = spec.body(payload.frame), spec.site(payload.frame)
        if body is not None:
            _payload_body(body, k, payload, np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))
        elif site is not None and site.frame is None:
            quat = (
                spec.resolve_orientation(spec.compiler.degree, spec.compiler.eulerseq, site.alt)
                if site.alt.type != mujoco.mjtOrientation.mjORIENTATION_QUAT
                else site.quat
            )
            _payload_body(site.parent, k, payload, site.pos, np.asarray(quat, dtype=float))
        else:
            raise MujocoModelError(
                "payload frame",
                payload.frame,
                f"is neither a body nor a site of {path} (outside a "
                "<frame>): name the body or site that carries the payload "
                "as its Pinocchio frame",
            )


def _payload_body(parent, k: int, payload, pos: np.ndarray, quat: np.ndarray) -> None:
    """The payload's body on ``parent`` at (pos, quat), its mass at ``offset`` in its frame."""
    body = parent.add_body(name=f"payload_{k}_{payload.frame}")
    _place(body, pos, quat)
    body.mass = payload.mass
    body.ipos = np.asarray(payload.offset, dtype=float)
    # The principal moments and axes (MuJoCo's fullinertia refuses a point mass or a
    # rod, whose inertia is singular; its diagonal inertia takes them). Payload refused
    # any but a rigid body's (A + B >= C); C is held to A + B against eigh's rounding.
    moments, axes = payload.principal_inertia()
    moments = np.maximum(moments, 0.0)
    moments[2] = min(moments[2], moments[0] + moments[1])
    if np.linalg.det(axes) < 0:
        axes[:, 0] = -axes[:, 0]
    body.inertia = moments
    body.iquat = _quat(axes)
    body.explicitinertial = True


def _set_linear(joint, name: str, value: float) -> None:
    """A joint's linear coefficient (damping, stiffness), its higher orders (MuJoCo 4's
    polynomial terms) zero."""
    setattr(joint, name, [value] + [0.0] * (len(getattr(joint, name)) - 1))


def _urdf_spec(arm: Arm, notes: list[str]) -> mujoco.MjSpec:
    """The arm's URDF in MuJoCo, compiled as Pinocchio reads it, without geoms, its locked
    joints welded (the module's docstring)."""
    spec = _parse(arm, notes)
    c = spec.compiler
    c.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    c.balanceinertia = False
    c.fusestatic = False
    c.discardvisual = True
    c.boundmass = 0.0
    c.boundinertia = 0.0
    for geom in list(spec.geoms):
        spec.delete(geom)
    for mesh in list(spec.meshes):
        spec.delete(mesh)
    model = arm.model
    _lock(spec, arm, {j.name for j in spec.joints if not model.existJointName(j.name)})
    _check_joints(spec, arm, "the model MuJoCo compiles from the URDF")
    for jid in range(1, model.njoints):  # 0 unless the loader set rotor inertias
        spec.joint(model.names[jid]).armature = float(model.armature[model.joints[jid].idx_v])
    return spec


def _parse_mjcf(path: str, notes: list[str]) -> mujoco.MjSpec:
    check_mjcf_files(path)  # its includes and assets, before MuJoCo opens them
    try:
        with compiling(notes):
            return mujoco.MjSpec.from_file(path)
    except ValueError as exc:
        raise MujocoModelError(
            "mujoco_model", path, f"MuJoCo cannot parse it: {_error_text(exc)}"
        ) from None


def mjcf_spec(path: str | os.PathLike, arm: Arm, notes: list[str] | None = None) -> mujoco.MjSpec:
    """The MjSpec of an MJCF model of ``arm`` (docs/engines.md, "An MJCF model"), before
    the plant's motors, unknowns and payloads: the user's physics, but

    - every actuator deleted (the plant's motors replace them), and the sensors and
      keyframes (sensors do not act; a keyframe's sizes would no longer fit);
    - the joints the arm locked at load (its fixed frames of the same name) welded as on
      the URDF path; any other joint the arm does not have, or an arm joint the MJCF lacks
      or has as another kind, refused (:class:`MujocoModelError` naming them all);
    - no passive force but the config's viscous friction (set with the motors): body
      ``gravcomp``, tendon stiffness, damping and frictionloss, and the medium's density,
      viscosity and wind zeroed, and the ``actuation`` and ``damper`` disable flags
      cleared (the plant's torques and damping must act).
    """
    path = os.fspath(path)
    spec = _parse_mjcf(path, notes if notes is not None else [])
    for element in (*spec.actuators, *spec.sensors, *spec.keys):
        spec.delete(element)
    model = arm.model
    locked = {
        j.name
        for j in spec.joints
        if not model.existJointName(j.name)
        and model.existFrame(j.name)
        and model.frames[model.getFrameId(j.name)].type == pin.FrameType.FIXED_JOINT
    }
    _lock(spec, arm, locked)
    _check_joints(spec, arm, path)
    for body in spec.bodies:
        body.gravcomp = 0.0
    for tendon in spec.tendons:
        for name in ("stiffness", "damping"):
            setattr(tendon, name, np.zeros_like(getattr(tendon, name)))
        tendon.frictionloss = 0.0
    o = spec.option
    o.density, o.viscosity, o.wind = 0.0, 0.0, np.zeros(3)
    bits = mujoco.mjtDisableBit
    o.disableflags &= ~int(bits.mjDSBL_ACTUATION | bits.mjDSBL_DAMPER)
    return spec


def mujoco_spec(
    arm: Arm,
    config: PlantConfig,
    E: np.ndarray,
    notes: list[str] | None = None,
    mjcf: str | None = None,
) -> mujoco.MjSpec:
    """The MjSpec of the true arm (see the module's docstring for every setting), from
    the arm's URDF or the MJCF file ``mjcf`` (:func:`mjcf_spec`), the plant's parameters E
    (:mod:`~dobac_pin.plant.unknowns`: its viscous friction and torque limit per Pinocchio
    velocity coordinate) and the config's payloads; MuJoCo's warnings while it parses the
    file go to ``notes``."""
    notes = notes if notes is not None else []
    spec = _urdf_spec(arm, notes) if mjcf is None else mjcf_spec(mjcf, arm, notes)
    viscous, limit = E[E_VISCOUS], E[E_LIMIT]
    model = arm.model
    for jid in range(1, model.njoints):
        j = model.joints[jid]
        joint = spec.joint(model.names[jid])
        joint.frictionloss = 0.0
        _set_linear(joint, "stiffness", 0.0)
        _set_linear(joint, "damping", viscous[j.idx_v])
        finite = bool(np.isfinite(limit[j.idx_v]))
        joint.actfrclimited = (
            mujoco.mjtLimited.mjLIMITED_TRUE if finite else mujoco.mjtLimited.mjLIMITED_FALSE
        )
        if finite:
            joint.actfrcrange = [-limit[j.idx_v], limit[j.idx_v]]
        motor = spec.add_actuator(
            name=f"motor_{model.names[jid]}",
            target=model.names[jid],
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
        )
        motor.set_to_motor()
        motor.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
    if mjcf is None:
        _add_payloads(spec, arm, config)
        spec.option.gravity = np.asarray(model.gravity.linear, dtype=float)
    else:  # the MJCF's own gravity: part of its model, measured in the gap
        _add_mjcf_payloads(spec, config, os.fspath(mjcf))
    spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    # mj_step would silently reset a diverged state to the home pose; the loop must see it.
    spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    return spec


def build_model(
    arm: Arm,
    config: PlantConfig,
    E: np.ndarray,
    integrator: str = "RK4",
    mjcf: str | None = None,
) -> tuple[mujoco.MjModel, list[str]]:
    """The compiled MuJoCo model of the true arm (:func:`mujoco_spec`) with ``integrator``
    (MuJoCo's, by its MJCF name), and MuJoCo's notes on the way (its warnings on the
    file, the parse and the compile): the one place a MuJoCo plant's model is compiled."""
    notes: list[str] = []
    spec = mujoco_spec(arm, config, E, notes, mjcf)
    try:
        with compiling(notes):
            mj_model = spec.compile()
    except ValueError as exc:
        raise MujocoModelError(
            "engine", "mujoco", f"MuJoCo cannot compile {arm.name}: {_error_text(exc)}"
        ) from None
    mj_model.opt.integrator = INTEGRATORS[integrator]
    return mj_model, notes
