"""Loading any arm: a URDF file, a URDF string, a shipped model or an example-robot-data name.

Joints can be locked by name (``pin.buildReducedModel``) to get a reduced model, e.g.
Panda's fingers. A floating-base model is refused with a message saying how to proceed.
"""

from __future__ import annotations

import contextlib
import io
import os
import sys
import warnings
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..exceptions import ConfigError, JointNotFound, ModelError, RobotNotFound, shown
from .arm import Arm, default_home, home_configuration
from .grippers import gripper_joints, mimic_joints, urdf_text
from .meshes import load_visuals
from .validate import check_model, check_urdf

BUILTIN_URDFS = ("two_link_planar", "single_link")


def builtin_urdf(name: str) -> Path:
    """Path of a URDF shipped with the package (``two_link_planar`` or ``single_link``)."""
    path = Path(str(resources.files("dobac_pin.model") / "urdf" / f"{name}.urdf"))
    if name not in BUILTIN_URDFS or not path.is_file():
        raise ModelError(
            f"no shipped URDF named {shown(name)} (shipped: {', '.join(BUILTIN_URDFS)})"
        )
    return path


def example_robot_names() -> list[str]:
    """Every model example-robot-data knows, floating or not."""
    # example-robot-data takes 0.3 s to import: only when a robot is asked for by name.
    from example_robot_data.robots_loader import ROBOTS

    return sorted(ROBOTS)


def fixed_base_candidates() -> list[str]:
    """example-robot-data models whose loader does not add a free-flyer root joint."""
    from example_robot_data.robots_loader import ROBOTS

    return sorted(name for name, loader in ROBOTS.items() if not loader.free_flyer)


@contextlib.contextmanager
def _quiet():
    """Silence the URDF parser's and loaders' chatter, Python's and the C++ libraries'.

    urdfdom prints its parse errors straight to file descriptor 2, below Python's
    sys.stderr; both descriptors are pointed at /dev/null for the duration.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            saved = []
            try:
                for fd in (1, 2):
                    try:
                        saved.append((fd, os.dup(fd)))
                    except OSError:
                        continue
                for stream in (sys.__stdout__, sys.__stderr__):
                    if stream is not None:
                        stream.flush()
                devnull = os.open(os.devnull, os.O_WRONLY)
                for fd, _ in saved:
                    os.dup2(devnull, fd)
                os.close(devnull)
                yield
            finally:
                for fd, copy in saved:
                    os.dup2(copy, fd)
                    os.close(copy)


def _home_length(value) -> int | None:
    """How many values a user's q_home holds (None for "mid")."""
    return None if isinstance(value, str) else int(np.size(value))


def _lock_joints(model, visual, q_home, lock):
    ids = []
    for name in lock:
        if not isinstance(name, str) or not model.existJointName(name):
            raise JointNotFound(str(name), [n for n in model.names[1:]])
        if model.getJointId(name) in ids:
            raise ConfigError("lock", list(lock), f"names joint {shown(name)} twice")
        ids.append(model.getJointId(name))
    if not ids:
        return model, visual, q_home
    if visual is not None:
        reduced, geoms = pin.buildReducedModel(model, [visual], ids, q_home)
        visual = geoms[0]
    else:
        reduced = pin.buildReducedModel(model, ids, q_home)
    # The home configuration of the kept joints.
    q_red = pin.neutral(reduced)
    for jid in range(1, reduced.njoints):
        src = model.joints[model.getJointId(reduced.names[jid])]
        dst = reduced.joints[jid]
        q_red[dst.idx_q : dst.idx_q + dst.nq] = q_home[src.idx_q : src.idx_q + src.nq]
    return reduced, visual, q_red


def _from_erd(name: str):
    import example_robot_data  # 0.3 s to import: only when a robot is asked for by name

    with _quiet():
        robot = example_robot_data.load(name)
    q0 = getattr(robot, "q0", None)
    return robot.model, robot.visual_model, q0, getattr(robot, "urdf", None)


def load_arm(
    source: str | os.PathLike,
    *,
    lock: tuple[str, ...] | list[str] = (),
    package_dirs: tuple[str, ...] | list[str] = (),
    name: str | None = None,
    tool_frame: str | None = None,
    q_home=None,
    unlock: bool = False,
) -> Arm:
    """Load a fixed-base arm.

    ``source``: a URDF file path (``package://`` URIs and relative mesh paths resolved
    against the file's folder and ``package_dirs``), a URDF XML string, a shipped model
    (``two_link_planar``, ``single_link``) or an example-robot-data name (``ur5``,
    ``panda``, ...). ``lock``: joint names fixed at the home configuration.

    ``q_home``: the home configuration (:func:`~dobac_pin.model.arm.home_configuration`):
    ``"mid"`` (the middle of each joint's limits), one value per joint in tangent order
    (an angle for a continuous joint; of the full model, or of the arm left after
    ``lock``), or nq configuration entries; finite and inside the limits. By default the
    model's SRDF posture (example-robot-data), else zero, except the joints whose zero is
    outside their limits, at the middle of their limits.

    The joints of a gripper's fingers (:func:`~dobac_pin.model.grippers.gripper_joints`:
    named finger, gripper or jaw, mimic joints, a pair of prismatic joints at the end of
    the chain) are locked at home too, unless ``unlock``; ``Arm.locked_grippers`` names
    them.

    Args:
        source: A URDF file's path, a URDF XML string, a shipped model's name or an
            example-robot-data name.
        lock: Names of joints to fix at the home configuration (a hand's fingers).
        package_dirs: Folders that ``package://`` URIs resolve against.
        name: The arm's name (default: the file's, or the robot's).
        tool_frame: The frame payloads go to by default (default: the last link's).
        q_home: The home configuration (see above); None: the default.
        unlock: Drive a gripper's finger joints instead of locking them at home.

    Returns:
        The :class:`~dobac_pin.model.Arm`: its Pinocchio model, the home configuration,
        the joints' names and limits.

    Raises:
        ModelError: a model that is not a fixed-base arm of revolute, continuous and
            prismatic joints, or one with unphysical inertias.
        ConfigError: a bad lock, package folder or home configuration.
    """
    text = os.fspath(source)
    lock = tuple(lock)
    early = () if unlock else tuple(j for j in mimic_joints(text) if j not in lock)
    check_urdf(text, lock + early, name)  # before urdfdom, which drops or accepts what is wrong
    urdf = None
    visual = None
    q0 = None
    if text.lstrip().startswith("<"):
        label = name or "urdf_string"
        try:
            with _quiet():
                model = pin.buildModelFromXML(text)
        except (RuntimeError, ValueError) as exc:
            raise ModelError(f"the URDF string is malformed: {str(exc).splitlines()[0]}") from exc
    elif text in BUILTIN_URDFS or Path(text).suffix.lower() in (".urdf", ".xml") or os.sep in text:
        path = builtin_urdf(text) if text in BUILTIN_URDFS else Path(text)
        label = name or (text if text in BUILTIN_URDFS else path.stem)
        if not path.is_file():
            raise ModelError(f"no URDF file at {shown(path)}: check the path")
        try:
            with _quiet():
                model = pin.buildModelFromUrdf(str(path))
        except (RuntimeError, ValueError) as exc:
            raise ModelError(
                f"{shown(path)} is not a valid URDF: {str(exc).splitlines()[0]}"
            ) from exc
        # Mesh by mesh: a missing one is a box and a MeshWarning, the others still load.
        visual = load_visuals(model, path, package_dirs, label)
        urdf = str(path)
    else:
        known = example_robot_names()
        if text not in known:  # the valid ones named: the arms it can load (no floating base)
            raise RobotNotFound(text, [*BUILTIN_URDFS, *fixed_base_candidates()])
        label = name or text
        try:
            model, visual, q0, urdf = _from_erd(text)
        except Exception as exc:  # the loaders raise whatever their parser raises
            raise ModelError(f"example-robot-data could not load {shown(text)}: {exc}") from exc
    home = q0 if q0 is not None else default_home(model)
    grippers = (
        ()
        if unlock
        else tuple(
            j
            for j in gripper_joints(model, urdf_text(urdf if urdf is not None else text))
            if j not in lock
        )
    )
    lock = lock + grippers
    check_model(model, label, lock, urdf)
    kept = q_home is not None and lock and _home_length(q_home) not in (model.nv, model.nq)
    if q_home is not None and not kept:  # the full model's (the locked joints stay there)
        home = home_configuration(model, q_home)
    model, visual, home = _lock_joints(model, visual, np.asarray(home, dtype=float), tuple(lock))
    if kept:  # one value per joint of the reduced arm
        home = home_configuration(model, q_home)
    q_home = home
    arm = Arm(
        model,
        name=label,
        q_home=q_home,
        tool_frame=tool_frame,
        urdf=urdf,
        visual_model=visual,
        package_dirs=tuple(map(str, package_dirs)),
        locked_grippers=grippers,
    )
    check_mass_matrix(arm)
    return arm


# The least inertia a moving joint may carry of its own [kg m^2, or kg for a prismatic
# joint]: a 1 g bead 1 mm from the axis. The smallest of the example-robot-data arms (a
# finger joint of the Psyonic hand) carries 2e-6, a 200-joint chain of 5 cm links 3e-5.
INERTIA_FLOOR = 1e-9


def check_mass_matrix(arm: Arm, q: np.ndarray | None = None) -> None:
    """Refuse a model whose mass matrix is singular (a massless moving link, say).

    Each joint must carry an inertia of its own: the Cholesky pivots of M(q), the inertia
    joint j moves with the joints before it free and those after it locked, must be
    above an absolute floor (:data:`INERTIA_FLOOR`, or the round-off of the largest
    diagonal). A relative test on the eigenvalues would refuse a long, well-posed chain,
    whose M spans many decades.
    """
    M = arm.mass_matrix(arm.q_home if q is None else q)
    n = M.shape[0]
    if not np.all(np.isfinite(M)):
        raise ModelError(f"{arm.name} has a mass matrix that is not finite: check its inertias")
    floor = max(INERTIA_FLOOR, 1e3 * np.finfo(float).eps * float(np.abs(np.diag(M)).max()))
    L = np.zeros_like(M)
    for j in range(n):
        pivot = M[j, j] - L[j, :j] @ L[j, :j]
        if not pivot > floor:
            raise ModelError(
                f"{arm.name} has a singular mass matrix: joint {shown(arm.joint_names[j])} carries "
                f"{pivot:.3g} kg m^2 (or kg) of inertia of its own, at most {floor:.3g}: give "
                "the links it moves mass and inertia, or lock the joint"
            )
        L[j, j] = np.sqrt(pivot)
        L[j + 1 :, j] = (M[j + 1 :, j] - L[j + 1 :, :j] @ L[j, :j]) / L[j, j]


def load_urdf(path: str | Path, name: str | None = None, **kwargs) -> Arm:
    """Load a fixed-base arm from a URDF file (:func:`load_arm` on a path)."""
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"no URDF file at {shown(path)}")
    return load_arm(path, name=name, **kwargs)


def load_builtin(name: str, **kwargs) -> Arm:
    """Load one of the shipped arms: ``two_link_planar`` or ``single_link``."""
    return load_arm(builtin_urdf(name), name=name, **kwargs)
