"""The true plant in MuJoCo: the same arm and the same unknowns, another physics engine.

:class:`MujocoPlant` loads the arm's URDF with MuJoCo's own URDF compiler (``MjSpec``) and
integrates it with MuJoCo's integrators (``mj_forward`` then ``mj_RungeKutta``,
``mj_Euler`` or ``mj_implicit``, as ``mj_step`` does), behind the interface of
:class:`~dobac_pin.plant.Plant`: ``stepper(dt)`` returns an object with ``load(q, v)``,
``q``, ``v``, ``tau`` and ``advance(t, u)`` (the acceleration at the tick start), so the
simulation loop drives it as any plant. The controller's nominal model stays Pinocchio;
``model`` is the true arm as Pinocchio sees it (payloads attached), which the oracle reads,
and the plant refuses to build unless MuJoCo's mass matrix and bias forces equal
Pinocchio's on it (:data:`SAME_ARM_TOLERANCE`).

What the MuJoCo model is made of, and why (docs/engines.md has the full table):

- the URDF, compiled with ``inertiafromgeom = false`` (the URDF's inertials only, as
  Pinocchio), ``balanceinertia = false`` (the inertias as given), ``fusestatic = false``
  (every link a body, so locked joints and payloads are placed by frame), each joint's
  ``armature`` Pinocchio's (0 from a URDF; example-robot-data's Talos sets rotor inertias
  from its SRDF, which Pinocchio's CRBA and ABA include), ``damping = 0`` and
  ``frictionloss = 0`` before the plant's own are set (MuJoCo reads the URDF's
  ``<dynamics>``, which Pinocchio's ABA ignores), no stiffness;
- no geoms: the collision and visual meshes are removed before compiling (contacts are off,
  as the Pinocchio plant has none; Meshcat draws Pinocchio's visual model);
- gravity from the Pinocchio model, ``timestep = dt / substeps``, the integrator named by
  ``integrator`` (RK4 to compare with Pinocchio's RK4, ``implicitfast`` as MuJoCo users
  run arms);
- viscous friction as each joint's ``damping`` (integrated implicitly by ``implicitfast``
  and ``Euler``, explicitly at every stage by RK4); the smoothed Coulomb friction
  ``coulomb tanh(v / smoothing)`` and the disturbance ``tau_d(t)`` as ``qfrc_applied``,
  written by MuJoCo's control callback at every evaluation of the dynamics (each RK4
  stage, at that stage's velocity and time), the same law as the Pinocchio plant's; not
  ``frictionloss``, which is a dry-friction constraint solved by MuJoCo's solver, another
  law (its force is not tanh(v / smoothing)), so the two engines could not be compared;
- the torque on motor actuators (gear 1, one per joint), limited by each joint's
  ``actuatorfrcrange`` at the plant's effort limits (MuJoCo's own saturation, the same
  numbers the Pinocchio plant clips at), unlimited with ``torque_limits = False``;
- joint position limits are MuJoCo's own (``range`` from the URDF, a soft constraint when a
  joint leaves it). The Pinocchio plant has none (ABA ignores the URDF's limits): the two
  engines agree while the joints stay within their limits;
- payloads as bodies welded at the payload's frame (its placement on the joint that carries
  it, as :func:`~dobac_pin.plant.attach_payload` puts it on Pinocchio's);
- joints locked at load (``lock=``, Panda's fingers) deleted from the MuJoCo model, their
  links welded where Pinocchio's reduced model has them; continuous joints (Pinocchio's
  (cos, sin), nq = 2) are MuJoCo hinges (one angle), mapped both ways.

Or from an MJCF file the user gives (``mjcf=``, :func:`mjcf_spec`): an independent model of
the arm, whose joints are matched to the arm's by name. The user's physics is kept
(compiler settings, inertias, geoms, armature, joint ranges, gravity, solver, equalities)
except what the comparison needs, the same as on the URDF path: the actuators (one motor
per joint at the arm's effort limits), the passive forces (the config's viscous friction
only), the unknown torques, payloads, contacts (off), timestep and integrator. Its M(q) and
bias forces may differ from the Pinocchio model's: the difference is measured
(:attr:`MujocoPlant.model_gap`), recorded in the results' meta and warned about
(:class:`MujocoModelGapWarning`) above :data:`GAP_WARNING`; the oracle, which reads the
Pinocchio model, refuses a plant whose gap exceeds :data:`SAME_ARM_TOLERANCE`.
"""

from __future__ import annotations

import contextlib
import copy
import os
import warnings
import weakref
from collections.abc import Callable

import mujoco
import numpy as np
import pinocchio as pin

from ..exceptions import ConfigError, ModelError
from ..model.arm import Arm
from ..model.limits import saturate
from .config import PlantConfig
from .engines import MUJOCO_INTEGRATORS, check_engine
from .mjcf_files import check_mjcf_files
from .pinocchio_plant import Plant
from .unknowns import E_AMP, E_COULOMB, E_LIMIT, E_OFFSET, E_VISCOUS, external_torque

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
# MuJoCo's sanity limit (mjMAXVAL, 1e10): a control of larger magnitude (or NaN) makes
# mj_forward warn "Nan, Inf or huge value in CTRL" and zero every control. The plant hands
# MuJoCo none: a limited joint's torque is saturated first (as the Pinocchio plant does,
# and as MuJoCo's force range would have), anything still beyond makes the state NaN.
MAX_CTRL = float(mujoco.mjMAXVAL)

# Pinocchio joints and the MuJoCo joint each one is (CIRCLE: Pinocchio's (cos, sin), nq = 2,
# a MuJoCo hinge's one angle).
_HINGE = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")
_CIRCLE = (
    "JointModelRUBX",
    "JointModelRUBY",
    "JointModelRUBZ",
    "JointModelRevoluteUnboundedUnaligned",
)
_SLIDE = ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned")


class MujocoModelError(ConfigError, ModelError):
    """An arm the MuJoCo plant cannot build: a bad setting (ConfigError) about the model
    (ModelError), naming the joint or the reason."""


class MujocoModelGapWarning(UserWarning):
    """An MJCF plant's mass matrix or bias forces differ from the arm's Pinocchio model
    (the controller's nominal one) by more than :data:`GAP_WARNING`, relative."""


# --- The control callback: the unknown torques at every evaluation of the dynamics --------
# MuJoCo has one control callback per process (mjcb_control); it is called by every
# mj_forward, and by each stage of mj_RungeKutta, with the stage's qvel and time. The
# callback looks up the MjData it is called for; MjData this module did not make go to the
# callback that was installed before (if any). It is installed while a plant or stepper
# that needs it lives, and removed during a compile (MuJoCo's compiler runs the dynamics on
# an MjData of its own, which a Python callback cannot be handed).
# Each entry holds its MjData, so that no other MjData can take its id while it is there.
_HANDLERS: dict[int, tuple[mujoco.MjData, Callable[[mujoco.MjData], None]]] = {}
_previous_control: list = [None]


def _control(m: mujoco.MjModel, d: mujoco.MjData) -> None:
    entry = _HANDLERS.get(id(d))
    if entry is not None and entry[0] is d:
        entry[1](d)
    elif _previous_control[0] is not None:
        _previous_control[0](m, d)


def _install_control() -> None:
    """Make :func:`_control` MuJoCo's control callback (keeping one set by someone else)."""
    current = mujoco.get_mjcb_control()
    if current is not _control:
        _previous_control[0] = current
        mujoco.set_mjcb_control(_control)


class _Unknowns:
    """qfrc_applied = -(coulomb tanh(v / smoothing) + tau_d(t)) in MuJoCo's dof order: the
    Pinocchio plant's law (:func:`~dobac_pin.plant.unknowns.external_torque`) without its
    viscous term, which is MuJoCo's joint damping."""

    def __init__(self, E: np.ndarray, dofs: np.ndarray, fn) -> None:
        order = np.argsort(dofs)  # MuJoCo dof i is Pinocchio velocity order[i]
        self.E = np.ascontiguousarray(E[:, order])
        self.E[E_VISCOUS] = 0.0
        self.dofs = dofs
        self.fn = fn
        self.out = np.empty(E.shape[1])

    def __call__(self, d: mujoco.MjData) -> None:
        out = self.out
        external_torque(d.time, d.qvel, self.E, out)
        if self.fn is not None:
            extra = np.empty_like(out)
            extra[self.dofs] = np.asarray(self.fn(d.time), dtype=float)
            out += extra
        np.negative(out, out=d.qfrc_applied)


def _register(owner, data: mujoco.MjData, handler: _Unknowns | None) -> None:
    """Route the control callback for ``data`` to ``handler`` while ``owner`` lives."""
    if handler is None:
        return
    _install_control()
    key = id(data)
    _HANDLERS[key] = (data, handler)
    weakref.finalize(owner, _unregister, data)


def _unregister(data: mujoco.MjData) -> None:
    """Forget an MjData's handler; the last one gone, give the callback back."""
    entry = _HANDLERS.get(id(data))
    if entry is not None and entry[0] is data:
        del _HANDLERS[id(data)]
    if not _HANDLERS and mujoco.get_mjcb_control() is _control:
        mujoco.set_mjcb_control(_previous_control[0])


@contextlib.contextmanager
def _noted(notes: list[str]):
    """MuJoCo's warnings into ``notes`` for the duration (its default handler prints them
    and appends them to MUJOCO_LOG.TXT in the working folder)."""
    warning = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(notes.append)
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(warning)


def _ctrl(u: np.ndarray, limit: np.ndarray, out: np.ndarray) -> bool:
    """out = the torque MuJoCo's actuators are given for u (Pinocchio's velocity order):
    u saturated at ``limit`` (inf where none); whether MuJoCo takes it (every entry within
    :data:`MAX_CTRL`, none NaN). Saturating first changes nothing MuJoCo would have applied
    (its force range clips at the same limit) but keeps a huge finite torque on a limited
    joint from being zeroed, as the Pinocchio plant clips it."""
    saturate(u, limit, out)
    return bool(np.all(np.abs(out) <= MAX_CTRL))


@contextlib.contextmanager
def _compiling(notes: list[str]):
    """No control callback for the duration (a compile), and MuJoCo's warnings into
    ``notes`` (its default handler prints them and appends them to MUJOCO_LOG.TXT in the
    working folder)."""
    control = mujoco.get_mjcb_control()
    mujoco.set_mjcb_control(None)
    try:
        with _noted(notes):
            yield
    finally:
        mujoco.set_mjcb_control(control)


# --- Building the MuJoCo model ---------------------------------------------------------------
def _quat(rotation: np.ndarray) -> np.ndarray:
    """MuJoCo's (w, x, y, z) of a rotation matrix."""
    x, y, z, w = pin.Quaternion(rotation).coeffs()
    return np.array([w, x, y, z])


def _error_text(exc: Exception) -> str:
    """MuJoCo's error message on one line (its second line names the element)."""
    return "; ".join(line.strip() for line in str(exc).splitlines() if line.strip())


def _kind(shortname: str) -> str:
    for kind, names in (("hinge", _HINGE), ("circle", _CIRCLE), ("slide", _SLIDE)):
        if shortname in names:
            return kind
    return ""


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
        with _compiling(notes):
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
            data.oMf[model.getFrameId(parent.name)].inverse()
            * data.oMf[model.getFrameId(body.name)]
        )
        gone.add(joint.name)
        spec.delete(joint)
        _place(body, placement.translation, _quat(placement.rotation))
    for eq in list(spec.equalities):
        if eq.name1 in gone or eq.name2 in gone:
            spec.delete(eq)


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
        kind = _kind(model.joints[jid].shortname())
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
        with _compiling(notes):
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


class _Layout:
    """Where each Pinocchio coordinate lives in MuJoCo's qpos, qvel and ctrl."""

    def __init__(self, arm: Arm, m: mujoco.MjModel) -> None:
        model = arm.model
        same_pin, same_mj, circle_pin, circle_mj = [], [], [], []
        self.dofs = np.empty(model.nv, dtype=int)  # MuJoCo dof of each Pinocchio velocity
        self.ctrl = np.empty(model.nv, dtype=int)  # the actuator of each Pinocchio velocity
        for jid in range(1, model.njoints):
            j = model.joints[jid]
            k = m.joint(model.names[jid]).id
            self.dofs[j.idx_v] = m.jnt_dofadr[k]
            self.ctrl[j.idx_v] = m.actuator(f"motor_{model.names[jid]}").id
            if _kind(j.shortname()) == "circle":
                circle_pin.append(j.idx_q)
                circle_mj.append(m.jnt_qposadr[k])
            else:
                same_pin.append(j.idx_q)
                same_mj.append(m.jnt_qposadr[k])
        self.same_pin, self.same_mj = np.array(same_pin, int), np.array(same_mj, int)
        self.circle_pin, self.circle_mj = np.array(circle_pin, int), np.array(circle_mj, int)
        self.identity = (
            len(circle_pin) == 0
            and np.array_equal(self.same_mj, np.arange(m.nq))
            and np.array_equal(self.same_pin, np.arange(m.nq))
            and np.array_equal(self.dofs, np.arange(m.nv))
        )

    def to_mujoco(self, q: np.ndarray, v: np.ndarray, d: mujoco.MjData) -> None:
        if self.identity:
            d.qpos[:] = q
            d.qvel[:] = v
            return
        qpos = d.qpos
        qpos[self.same_mj] = q[self.same_pin]
        qpos[self.circle_mj] = np.arctan2(q[self.circle_pin + 1], q[self.circle_pin])
        d.qvel[self.dofs] = v

    def from_mujoco(self, d: mujoco.MjData, q: np.ndarray, v: np.ndarray) -> None:
        if self.identity:
            q[:] = d.qpos
            v[:] = d.qvel
            return
        qpos = d.qpos
        q[self.same_pin] = qpos[self.same_mj]
        q[self.circle_pin] = np.cos(qpos[self.circle_mj])
        q[self.circle_pin + 1] = np.sin(qpos[self.circle_mj])
        v[:] = d.qvel[self.dofs]

    def velocity(self, x: np.ndarray) -> np.ndarray:
        """A MuJoCo dof-ordered vector (qacc, qfrc_*) in Pinocchio's velocity order (a copy)."""
        return x[self.dofs]


class MujocoPlant(Plant):
    """The true arm in MuJoCo (see the module's docstring): the same unknowns as
    :class:`~dobac_pin.plant.Plant` (whose ``model``, ``external`` and friction,
    disturbance and saturation accessors it shares), MuJoCo's dynamics and integrators.

    ``integrator``: MuJoCo's, by its MJCF name (:data:`INTEGRATORS`); the config's
    ``substeps`` set ``timestep = dt / substeps``; the config's own ``integrator`` (the
    Pinocchio plant's) must stay "rk4". ``mjcf``: an MJCF file of the arm to build from
    instead of its URDF (:func:`mjcf_spec`); ``model_gap`` says how far its M(q) and bias
    forces are from ``model``'s (relative, the largest over :data:`GAP_STATES` random
    states; on the URDF path at most :data:`SAME_ARM_TOLERANCE`, or the plant is refused).
    """

    engine = "mujoco"

    def __init__(
        self,
        arm: Arm,
        config: PlantConfig | None = None,
        integrator: str = "RK4",
        disturbance: Callable[[float], np.ndarray] | None = None,
        mjcf: str | os.PathLike | None = None,
    ) -> None:
        check_engine("mujoco", integrator)
        self.integrator = integrator
        self.mujoco_model = None if mjcf is None else os.fspath(mjcf)
        super().__init__(arm, config, disturbance)

    @property
    def engine_meta(self) -> dict:
        """What a result's meta records of the engine (and of the MJCF file, if any)."""
        meta = {
            "engine": "mujoco",
            "mujoco_integrator": self.integrator,
            "mujoco_version": mujoco.__version__,
        }
        if self.mujoco_model is not None:
            meta.update(mujoco_model=self.mujoco_model, mujoco_model_gap=self.model_gap)
        return meta

    @property
    def model_is_truth(self) -> bool:
        """Whether ``model`` (Pinocchio's, what the oracle reads) is the arm MuJoCo
        integrates, to :data:`SAME_ARM_TOLERANCE`."""
        return self.model_gap <= SAME_ARM_TOLERANCE

    @Plant.config.setter
    def config(self, config: PlantConfig) -> None:
        if isinstance(config, PlantConfig):
            check_engine("mujoco", self.integrator, config)
        Plant.config.fset(self, config)
        if hasattr(self, "_data"):  # a new config: the old MjData's handler goes
            _unregister(self._data)
        arm = self.arm
        # MuJoCo's warnings on the URDF, parse, compile and dynamics (the steppers' too)
        self.mujoco_notes: list[str] = []
        spec = mujoco_spec(arm, self.config, self.E, self.mujoco_notes, self.mujoco_model)
        try:
            with _compiling(self.mujoco_notes):
                self.mj_model = spec.compile()
        except ValueError as exc:
            raise MujocoModelError(
                "engine", "mujoco", f"MuJoCo cannot compile {arm.name}: {_error_text(exc)}"
            ) from None
        self.mj_model.opt.integrator = INTEGRATORS[self.integrator]
        self.layout = _Layout(arm, self.mj_model)
        self._data = mujoco.MjData(self.mj_model)  # for acceleration() and friends
        _register(self, self._data, self.unknowns_handler())
        if self.mujoco_model is None:
            self._check_same_arm()
        else:
            self._measure_gap()

    def unknowns_handler(self) -> _Unknowns | None:
        """The control callback's law for one MjData of this plant, or None when there is
        nothing but viscous friction (all of it MuJoCo's joint damping)."""
        E = self.E
        if self._disturbance_fn is None and not np.any(E[[E_COULOMB, E_AMP, E_OFFSET]]):
            return None
        return _Unknowns(E, self.layout.dofs, self._disturbance_fn)

    def _forward(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> mujoco.MjData:
        """mj_forward at (t, q, v) under ``tau`` (MuJoCo's warnings into the notes); qacc
        NaN for a torque MuJoCo would zero (:func:`_ctrl`), as Pinocchio's ABA gives."""
        d, layout = self._data, self.layout
        layout.to_mujoco(np.asarray(q, dtype=float), np.asarray(v, dtype=float), d)
        d.time = float(t)
        u = np.empty(self.nv)
        good = _ctrl(np.asarray(tau, dtype=float), self.E[E_LIMIT], u)
        d.ctrl[layout.ctrl] = u if good else 0.0
        with _noted(self.mujoco_notes):
            mujoco.mj_forward(self.mj_model, d)
        if not good:
            d.qacc[:] = np.nan
        return d

    def gap(self, states: int = 1) -> tuple[float, str, str]:
        """The largest relative difference (to the largest entry) between MuJoCo's mass
        matrix and bias forces and Pinocchio's on the plant's model (payloads attached),
        over ``states`` seeded random states about home, with the joint and the quantity
        ("mass matrix" or "bias forces") where it is largest."""
        model, nv = self.model, self.nv
        rng = np.random.default_rng(0)
        worst = (0.0, self.arm.joint_names[0], "mass matrix")
        for _ in range(states):
            q = pin.integrate(model, self.arm.q_home, rng.uniform(-0.3, 0.3, nv))
            v = rng.uniform(-1.0, 1.0, nv)
            d = self._forward(0.0, q, v, np.zeros(nv))
            M = np.zeros((self.mj_model.nv, self.mj_model.nv))
            mujoco.mj_fullM(self.mj_model, d, M)
            dofs = self.layout.dofs
            bias_mj = self.layout.velocity(d.qfrc_bias)
            M_pin = Plant.mass_matrix(self, q)  # crba on the plant's Pinocchio model
            bias_pin = pin.rnea(model, self.data, q, v, np.zeros(nv))
            for what, a, b in (
                ("mass matrix", M[np.ix_(dofs, dofs)], M_pin),
                ("bias forces", bias_mj, bias_pin),
            ):
                err = np.abs(a - b) / max(float(np.abs(b).max()), 1e-300)
                if err.max() > worst[0]:
                    i = int(np.unravel_index(err.argmax(), err.shape)[0])
                    worst = (float(err.max()), self.arm.joint_names[i], what)
        return worst

    def _check_same_arm(self) -> None:
        """Refuse a MuJoCo model whose M(q) and bias forces differ from Pinocchio's on the
        plant's model (payloads attached) at a test state: then it is another arm, and
        neither the comparison nor the oracle would hold."""
        self.model_gap, joint, what = self.gap()
        if self.model_gap > SAME_ARM_TOLERANCE:
            raise MujocoModelError(
                f"joint {joint!r}",
                f"{self.model_gap:.3g}",
                f"MuJoCo's {what} of {self.arm.name} differs from Pinocchio's by this much "
                f"(relative, at most {SAME_ARM_TOLERANCE:g}): its URDF compiler reads "
                "another arm",
            )

    def _measure_gap(self) -> None:
        """An MJCF model may be another arm than the controller's: measure by how much,
        and warn above :data:`GAP_WARNING`."""
        self.model_gap, joint, what = self.gap(GAP_STATES)
        if self.model_gap > GAP_WARNING:
            warnings.warn(
                f"the MJCF model {self.mujoco_model} is not {self.arm.name}'s Pinocchio model: "
                f"their {what} differ by {self.model_gap:.3g} relative (largest at joint "
                f"{joint!r}); the controller's nominal model and the oracle's truth are "
                "Pinocchio's",
                MujocoModelGapWarning,
                stacklevel=4,
            )

    # --- Dynamics, from MuJoCo ---------------------------------------------------------------
    def acceleration(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """v' from MuJoCo's mj_forward: the torque through the actuators (saturated at
        their force range), friction and tau_d(t) as in the simulation, joint limits."""
        return self.layout.velocity(self._forward(t, q, v, tau).qacc).copy()

    def inverse_dynamics(self, t: float, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """The torque that produces v' = a (MuJoCo's mj_inverse, plus the unknown torques
        the control callback applies), ignoring the actuators' force range."""
        d = self._forward(t, q, v, np.zeros(self.nv))
        d.qacc[self.layout.dofs] = a
        mujoco.mj_inverse(self.mj_model, d)
        return self.layout.velocity(d.qfrc_inverse - d.qfrc_applied)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) from MuJoCo (mj_fullM), in Pinocchio's joint order."""
        d = self._forward(0.0, q, np.zeros(self.nv), np.zeros(self.nv))
        M = np.zeros((self.mj_model.nv, self.mj_model.nv))
        mujoco.mj_fullM(self.mj_model, d, M)
        return M[np.ix_(self.layout.dofs, self.layout.dofs)]

    def stepper(self, dt: float) -> MujocoStepper:
        """MuJoCo's integrator over periods of ``dt`` (``config.substeps`` steps of
        ``dt / substeps``), with its own MjData."""
        return MujocoStepper(self, dt)


class MujocoStepper:
    """Advances one MuJoCo plant over a control period ``dt`` under a held torque.

    ``q``, ``v`` (Pinocchio's coordinates) and ``tau`` (the torque MuJoCo's actuators
    applied over the last period, after their force range) are updated in place by
    :meth:`advance`, which returns MuJoCo's acceleration at the tick start (``qacc`` of
    its ``mj_forward`` there: the ground truth the loop logs). The loop's fused tick never
    applies (``fused`` is False): it drives Pinocchio's RK4 stages.
    """

    fused = False

    def __init__(self, plant: MujocoPlant, dt: float) -> None:
        self.plant = plant
        self.substeps = plant.config.substeps
        self.h = dt / self.substeps
        self.m = copy.copy(plant.mj_model)
        self.m.opt.timestep = self.h
        self.d = mujoco.MjData(self.m)
        self.layout = plant.layout
        self.model, self.E = plant.model, plant.E
        self.vector_space = plant.vector_space
        self.q = np.zeros(plant.nq)
        self.v = np.zeros(plant.nv)
        self.tau = np.zeros(plant.nv)
        self._limit = plant.E[E_LIMIT]
        self._u = np.zeros(plant.nv)
        integrator = plant.integrator
        self._integrate = (
            (lambda m, d: mujoco.mj_RungeKutta(m, d, 4))
            if integrator == "RK4"
            else mujoco.mj_Euler
            if integrator == "Euler"
            else mujoco.mj_implicit
        )
        self._handler = plant.unknowns_handler()
        _register(self, self.d, self._handler)

    def load(self, q: np.ndarray, v: np.ndarray) -> None:
        self.q[:] = q
        self.v[:] = v
        self.layout.to_mujoco(self.q, self.v, self.d)

    def advance(self, t: float, u: np.ndarray) -> np.ndarray:
        """Hold u over [t, t + dt] (saturated at the effort limits, as MuJoCo's actuators
        would); returns the acceleration at t. A NaN u, or one beyond MuJoCo's
        :data:`MAX_CTRL` on an unlimited joint, makes the state NaN (the loop sees a
        divergence, as on the Pinocchio plant), where MuJoCo would zero every control and go
        on. MuJoCo's warnings while stepping go to the plant's ``mujoco_notes``."""
        m, d, layout = self.m, self.d, self.layout
        if self._handler is not None:
            _install_control()  # (unless another library replaced it since)
        if not _ctrl(u, self._limit, self._u):
            self.q[:] = np.nan
            self.v[:] = np.nan
            self.tau[:] = self._u
            return np.full(self.v.shape, np.nan)
        d.time = float(t)
        d.ctrl[layout.ctrl] = self._u
        a0 = None
        warning = mujoco.get_mju_user_warning()  # (_noted, inline: this runs every tick)
        mujoco.set_mju_user_warning(self.plant.mujoco_notes.append)
        try:
            for _ in range(self.substeps):
                mujoco.mj_forward(m, d)
                if a0 is None:
                    a0 = layout.velocity(d.qacc)
                    self.tau[:] = layout.velocity(d.qfrc_actuator)
                self._integrate(m, d)
        finally:
            mujoco.set_mju_user_warning(warning)
        layout.from_mujoco(d, self.q, self.v)
        return a0
