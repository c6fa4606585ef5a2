"""The arm as the controller knows it: a nominal Pinocchio model, its home configuration
and its tool frame.

The controller's ``g(x) = M(q)^-1`` comes from this model only; the true plant
(:mod:`dobac_pin.plant`) builds its own copy and adds what the controller does not know.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from .._validation import as_vector
from ..exceptions import ConfigError, FloatingBaseError, FrameNotFound, ModelError, shown
from .limits import effort_limits
from .linalg import symmetrize

# Joints that make a base float (6-DOF free flyer, 3-DOF planar): not an actuated arm joint.
FLOATING_JOINTS = ("JointModelFreeFlyer", "JointModelPlanar")
# Joints whose configuration space is R^nv with pin.integrate(q, v) = q + v.
_ADDITIVE_JOINTS = (
    "JointModelRX",
    "JointModelRY",
    "JointModelRZ",
    "JointModelRevoluteUnaligned",
    "JointModelPX",
    "JointModelPY",
    "JointModelPZ",
    "JointModelPrismaticUnaligned",
    "JointModelTranslation",
)


# A position limit beyond this [rad or m] is no limit (URDFs without one get +-1.8e308).
NO_POSITION_LIMIT = 1e10


def joint_limits(model: pin.Model) -> tuple[np.ndarray, np.ndarray]:
    """Per velocity coordinate, the (lower, upper) position limits of the model's joints
    in joint coordinates; +-inf for continuous joints (nq = 2, nv = 1) and none given."""
    lo, hi = np.full(model.nv, -np.inf), np.full(model.nv, np.inf)
    for jid in range(1, model.njoints):
        j = model.joints[jid]
        if j.nq == j.nv:
            lo[j.idx_v : j.idx_v + j.nv] = model.lowerPositionLimit[j.idx_q : j.idx_q + j.nq]
            hi[j.idx_v : j.idx_v + j.nv] = model.upperPositionLimit[j.idx_q : j.idx_q + j.nq]
    lo[lo < -NO_POSITION_LIMIT], hi[hi > NO_POSITION_LIMIT] = -np.inf, np.inf
    return lo, hi


def _mid(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The middle of each finite range, 0 where a joint has no limit."""
    finite = np.isfinite(lo) & np.isfinite(hi)
    return np.where(finite, (np.where(finite, lo, 0) + np.where(finite, hi, 0)) / 2, 0.0)


def default_home(model: pin.Model) -> np.ndarray:
    """The home configuration of a model without one: zero (``pin.neutral``), except the
    joints whose zero lies outside their position limits, at the middle of their limits."""
    lo, hi = joint_limits(model)
    coords = np.where((lo > 0) | (hi < 0), _mid(lo, hi), 0.0)
    return pin.integrate(model, pin.neutral(model), coords)


# Names a tool frame goes by (lower case), most specific first: a frame whose name is one
# of them, or ends in "_" and one of them, is the arm's tool frame.
TOOL_FRAME_NAMES = ("tcp", "tool0", "tool", "eef", "ee", "ee_link", "end_effector", "tip")


def default_tool_frame(model: pin.Model) -> str:
    """The arm's tool frame when none is given: among the frames on the last joint of the
    kinematic chain (Pinocchio numbers joints depth first, so the last is a leaf), the
    first named like a tool (:data:`TOOL_FRAME_NAMES`: ``tcp``, ``tool0``, ``*_ee``...),
    else the last of them (a link's frame before a joint's of the same name)."""
    last = model.njoints - 1
    on_last = [f.name for f in model.frames if f.parentJoint == last] or [model.frames[-1].name]
    bodies = [f.name for f in model.frames if f.parentJoint == last and f.type == pin.BODY]
    for word in TOOL_FRAME_NAMES:
        for name in bodies + on_last:  # a link before the fixed joint that carries it
            low = name.lower()
            if low == word or low.endswith("_" + word):
                return name
    return on_last[-1]


class HomePoseError(ConfigError, ModelError):
    """A home pose the model cannot take (length, finiteness, limits): a bad value
    (ConfigError) about the model (ModelError)."""


def home_configuration(model: pin.Model, value, name: str = "q_home") -> np.ndarray:
    """A home configuration from what a user gives: ``"mid"`` (the middle of each joint's
    limits, 0 for joints without), nv joint coordinates in tangent order (an angle for a
    continuous joint) or, where nq != nv, nq configuration entries. Refused (HomePoseError)
    unless finite and inside the position limits."""
    lo, hi = joint_limits(model)
    if isinstance(value, str):
        if value.strip().lower() != "mid":
            raise HomePoseError(name, value, "must be 'mid' or one number per joint")
        return pin.integrate(model, pin.neutral(model), _mid(lo, hi))
    try:
        values = as_vector(name, value, positive=False)
    except ConfigError as exc:
        raise HomePoseError(exc.field, exc.value, exc.requirement) from None
    if len(values) == model.nv:
        q = pin.integrate(model, pin.neutral(model), np.array(values))
    elif len(values) == model.nq:
        q = np.array(values)
        for jid in range(1, model.njoints):  # a continuous joint's (cos, sin) on the circle
            j = model.joints[jid]
            if j.nq == 2 and j.nv == 1 and not np.isclose(np.hypot(*q[j.idx_q : j.idx_q + 2]), 1):
                raise HomePoseError(
                    name,
                    values,
                    f"joint {shown(model.names[jid])} takes (cos, sin) "
                    "of unit norm, or give one angle per joint",
                )
    else:
        raise HomePoseError(
            name,
            values,
            f"needs {model.nv} values, one per joint in tangent "
            "order (an angle for a continuous joint), or 'mid'",
        )
    coords = pin.difference(model, pin.neutral(model), q)
    names = [model.names[j] for j in range(1, model.njoints) for _ in range(model.joints[j].nv)]
    for k in range(model.nv):
        if not lo[k] - 1e-9 <= coords[k] <= hi[k] + 1e-9:
            raise HomePoseError(
                name,
                values,
                f"joint {shown(names[k])} at {coords[k]:.4g} is outside "
                f"its limits [{lo[k]:.4g}, {hi[k]:.4g}]",
            )
    return q


@dataclass
class Arm:
    """A fixed-base arm: a Pinocchio model, its name, home configuration and tool frame."""

    model: pin.Model
    name: str = "arm"
    q_home: np.ndarray | None = None
    tool_frame: str | None = None
    urdf: str | None = None  # path of the URDF it came from, when known
    visual_model: object = None  # pin.GeometryModel of the visuals, when loaded
    package_dirs: tuple[str, ...] = ()
    #: The finger joints :func:`~dobac_pin.model.load_arm` locked at home on its own
    #: (``unlock=False``), beside those it was asked to lock.
    locked_grippers: tuple[str, ...] = ()
    data: pin.Data = field(init=False, repr=False)

    def __post_init__(self) -> None:
        model = self.model
        for jid in range(1, model.njoints):
            if model.joints[jid].shortname() in FLOATING_JOINTS:
                raise FloatingBaseError(self.name, model.names[jid])
        if model.nv == 0:
            raise ModelError(f"{self.name} has no moving joint")
        self.data = model.createData()
        if self.q_home is None:
            self.q_home = default_home(model)
        self.q_home = np.asarray(self.q_home, dtype=float).copy()
        if self.q_home.shape != (model.nq,):
            raise ModelError(f"q_home has shape {self.q_home.shape}, expected ({model.nq},)")
        if self.tool_frame is None:
            self.tool_frame = default_tool_frame(model)
        self.frame_id(self.tool_frame)

    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv

    @property
    def vector_space(self) -> bool:
        """Whether the configuration space is R^nv (revolute and prismatic joints only):
        then q - q_home are the joint coordinates and pin.integrate is addition."""
        return self.model.nq == self.model.nv and all(
            self.model.joints[j].shortname() in _ADDITIVE_JOINTS
            for j in range(1, self.model.njoints)
        )

    @property
    def joint_names(self) -> list[str]:
        """Names of the nv velocity coordinates' joints (one entry per velocity)."""
        names = []
        for jid in range(1, self.model.njoints):
            names += [self.model.names[jid]] * self.model.joints[jid].nv
        return names

    def frame_id(self, name: str) -> int:
        if not self.model.existFrame(name):
            raise FrameNotFound(name, [f.name for f in self.model.frames])
        return self.model.getFrameId(name)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) from ``pin.crba``, symmetrised."""
        return symmetrize(pin.crba(self.model, self.data, q))

    def minverse(self, q: np.ndarray) -> np.ndarray:
        """g(x) = M(q)^-1 from ``pin.computeMinverse``, symmetrised."""
        return symmetrize(pin.computeMinverse(self.model, self.data, q))

    def effort_limits(self, enabled: bool = True) -> np.ndarray:
        """The URDF's effort limit per velocity coordinate (inf where none is given)."""
        return effort_limits(self.model, enabled)

    def configuration(self, s: np.ndarray) -> np.ndarray:
        """Configuration reached from the home configuration by the tangent vector s."""
        return pin.integrate(self.model, self.q_home, s)

    def position_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Per velocity coordinate, the (lower, upper) joint position limits in absolute
        joint coordinates (those of :meth:`angles`); +-inf for continuous joints."""
        return joint_limits(self.model)

    def angles(self, q: np.ndarray) -> np.ndarray:
        """Absolute joint coordinates (angle of a continuous joint in (-pi, pi])."""
        return pin.difference(self.model, pin.neutral(self.model), q)

    def prismatic_mask(self) -> np.ndarray:
        """True for the velocity coordinates of prismatic joints (metres, not radians)."""
        mask = np.zeros(self.nv, dtype=bool)
        for jid in range(1, self.model.njoints):
            j = self.model.joints[jid]
            if "Prismatic" in j.shortname() or j.shortname() in (
                "JointModelPX",
                "JointModelPY",
                "JointModelPZ",
            ):
                mask[j.idx_v : j.idx_v + j.nv] = True
        return mask

    def difference(self, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
        """q1 - q0 in tangent coordinates: ``pin.difference(model, q0, q1)``."""
        return pin.difference(self.model, q0, q1)

    def coordinates(self, q: np.ndarray) -> np.ndarray:
        """Joint angles (tangent coordinates about home): ``pin.difference(q_home, q)``."""
        return pin.difference(self.model, self.q_home, q)
