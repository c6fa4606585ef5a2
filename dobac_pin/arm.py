"""The arm as the controller knows it: a nominal Pinocchio model and its mass matrix.

The controller's ``g(x) = M(q)^-1`` (DOBAC.md Sec. 1) comes from this model only; the
true plant (dobac_pin.plant) builds its own copy and adds what the controller does not
know.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin
from numba import njit

from .exceptions import FloatingBaseError, FrameNotFound, ModelError

BUILTIN_URDFS = ("two_link_planar", "single_link")
# Joints that make a base float (6-DOF free flyer, 3-DOF planar): not an actuated arm joint.
FLOATING_JOINTS = ("JointModelFreeFlyer", "JointModelPlanar")


def builtin_urdf(name: str) -> Path:
    """Path of a URDF shipped with the package (``two_link_planar`` or ``single_link``)."""
    path = Path(str(resources.files("dobac_pin.urdf") / f"{name}.urdf"))
    if not path.is_file():
        raise ModelError(f"no shipped URDF named {name!r} (shipped: {', '.join(BUILTIN_URDFS)})")
    return path


@njit(cache=True)
def symmetrized(upper):
    """A copy of the matrix with its lower triangle mirrored from the upper one."""
    out = upper.copy()
    n = out.shape[0]
    for i in range(n):
        for j in range(i):
            out[i, j] = out[j, i]
    return out


# Outcomes of spd_solve.
SOLVED, NOT_POSITIVE_DEFINITE, NOT_FINITE = 0, 1, 2


@njit(cache=True)
def spd_solve(upper, b, L, x):
    """Solve A x = b for a symmetric positive definite A given by its upper triangle
    (pin.crba's output), by Cholesky A = L L^T into the work matrix L; in place, no
    allocation (the compiled steps call it every tick).

    Returns SOLVED, NOT_FINITE (b or A has a NaN or inf; x undefined) or
    NOT_POSITIVE_DEFINITE (a pivot <= 0: a mass matrix that is singular, i.e. a
    degenerate model; x undefined).
    """
    n = b.shape[0]
    for i in range(n):
        if not np.isfinite(b[i]):
            return NOT_FINITE
        for j in range(i, n):
            if not np.isfinite(upper[i, j]):
                return NOT_FINITE
    for j in range(n):
        d = upper[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if not d > 0.0:
            return NOT_POSITIVE_DEFINITE
        d = np.sqrt(d)
        L[j, j] = d
        for i in range(j + 1, n):
            acc = upper[j, i]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            L[i, j] = acc / d
    for i in range(n):  # L y = b
        acc = b[i]
        for k in range(i):
            acc -= L[i, k] * x[k]
        x[i] = acc / L[i, i]
    for i in range(n - 1, -1, -1):  # L^T x = y
        acc = x[i]
        for k in range(i + 1, n):
            acc -= L[k, i] * x[k]
        x[i] = acc / L[i, i]
    return SOLVED


def symmetrize(upper: np.ndarray) -> np.ndarray:
    """Full symmetric matrix from the upper triangle that crba/computeMinverse fill."""
    return symmetrized(upper)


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
            self.q_home = pin.neutral(model)
        self.q_home = np.asarray(self.q_home, dtype=float).copy()
        if self.q_home.shape != (model.nq,):
            raise ModelError(f"q_home has shape {self.q_home.shape}, expected ({model.nq},)")
        if self.tool_frame is None:
            self.tool_frame = model.frames[len(model.frames) - 1].name
        self.frame_id(self.tool_frame)

    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv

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

    def configuration(self, s: np.ndarray) -> np.ndarray:
        """Configuration reached from the home configuration by the tangent vector s."""
        return pin.integrate(self.model, self.q_home, s)

    def position_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Per velocity coordinate, the (lower, upper) joint position limits in absolute
        joint coordinates (those of :meth:`angles`); +-inf for continuous joints."""
        lo, hi = np.full(self.nv, -np.inf), np.full(self.nv, np.inf)
        for jid in range(1, self.model.njoints):
            j = self.model.joints[jid]
            if j.nq == j.nv:
                lo[j.idx_v : j.idx_v + j.nv] = self.model.lowerPositionLimit[
                    j.idx_q : j.idx_q + j.nq
                ]
                hi[j.idx_v : j.idx_v + j.nv] = self.model.upperPositionLimit[
                    j.idx_q : j.idx_q + j.nq
                ]
        return lo, hi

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


def load_urdf(path: str | Path, name: str | None = None, **kwargs) -> Arm:
    """Load a fixed-base arm from a URDF file."""
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"no URDF file at {path}")
    try:
        model = pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError) as exc:
        raise ModelError(f"{path} is not a readable URDF: {str(exc).splitlines()[0]}") from exc
    return Arm(model, name=name or model.name or path.stem, urdf=str(path), **kwargs)


def load_builtin(name: str, **kwargs) -> Arm:
    """Load one of the shipped arms: ``two_link_planar`` or ``single_link``."""
    return load_urdf(builtin_urdf(name), name=name, **kwargs)
