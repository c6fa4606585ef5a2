"""An arm's visual meshes, loaded one by one: a missing mesh costs its link's look only.

Pinocchio's ``buildGeomFromUrdf`` fails wholesale when one mesh cannot be found, so the
URDF's ``<visual>`` meshes are resolved here first, each by itself:

- ``package://NAME/REST``: ``DIR/NAME/REST`` for each ``package_dirs`` DIR, then each
  folder of ``$ROS_PACKAGE_PATH``, then the URDF's own folder and its parents (a parent
  named NAME, or holding a folder NAME: most users' trees, such as
  ``ur_description/urdf/ur5.urdf`` beside ``ur_description/meshes/``), then a parent
  holding REST itself (a package folder that is named otherwise);
- ``file://PATH`` and absolute paths as they are; relative paths against the URDF's
  folder.

The geometry model is then built from a copy of the URDF whose meshes are absolute paths,
and where a mesh could not be found or read, a box of its link's size (from the link's
origin to its child joints) in :data:`STAND_IN_RGBA`. :func:`load_visuals` warns
(:class:`MeshWarning`) which meshes are stand-ins and the ``--package-dir`` that would
find them.
"""

from __future__ import annotations

import contextlib
import io
import os
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

from ..exceptions import shown

STAND_IN_RGBA = (0.95, 0.55, 0.15, 1.0)  # the box drawn for a missing mesh: orange
STAND_IN_MATERIAL = "dobac_missing_mesh"


class MeshWarning(UserWarning):
    """Some of an arm's visual meshes could not be loaded and are drawn as boxes."""


@dataclass(frozen=True)
class Resolution:
    """Where a mesh URI led: ``path`` (None: not found) and, for ``package://NAME``, the
    folder found to be that package and how (``given``, ``ROS_PACKAGE_PATH``, ``parent``,
    ``contents``: a parent holding the file under another folder name)."""

    uri: str
    path: Path | None
    package: str | None = None
    package_root: Path | None = None
    how: str | None = None


@dataclass(frozen=True)
class MissingMesh:
    """A visual mesh drawn as a stand-in box: its link, URI, and why."""

    link: str
    uri: str
    reason: str  # "not found" or "unreadable (...)"
    resolution: Resolution


@dataclass
class VisualReport:
    """What loading the visuals found: ``loaded`` {URI: file}, ``missing`` stand-ins."""

    urdf: Path
    loaded: dict[str, Path] = field(default_factory=dict)
    missing: list[MissingMesh] = field(default_factory=list)
    package_dirs: tuple[str, ...] = ()

    def messages(self, label: str) -> list[str]:
        """One line per package (or folder) with missing meshes: which, and how to fix."""
        groups: dict[tuple, list[MissingMesh]] = {}
        for m in self.missing:
            key = (m.resolution.package, m.reason if m.reason != "not found" else "")
            groups.setdefault(key, []).append(m)
        total = len(self.loaded) + len(self.missing)
        return [
            f"{label}: {len(ms)} of {total} visual meshes {_verb(reason)}, drawn as orange "
            f"boxes: {', '.join(f'{m.uri} (link {m.link})' for m in ms)}; "
            + self._hint(package, ms[0].resolution, reason)
            for (package, reason), ms in groups.items()
        ]

    def _hint(self, package: str | None, res: Resolution, reason: str) -> str:
        if reason:
            return "replace or re-export those files"
        if package is None:
            return f"relative paths are read from the URDF's folder {self.urdf.parent}"
        if res.package_root is not None:
            where = {
                "given": "given with --package-dir",
                "ROS_PACKAGE_PATH": "on $ROS_PACKAGE_PATH",
                "parent": "found above the URDF",
                "contents": "found above the URDF",
            }[res.how or "parent"]
            return (
                f"package {shown(package)} is {res.package_root} ({where}) and the files are not "
                "there: restore them, or pass --package-dir DIR with DIR/"
                f"{package}/... holding them"
            )
        looked = ", ".join(self.package_dirs) or "no --package-dir"
        return (
            f"no folder {shown(package)} above {self.urdf.parent} ({looked}): pass --package-dir "
            f"DIR, DIR being the folder that holds {package}/"
        )


def _verb(reason: str) -> str:
    return "not found" if not reason else f"unreadable ({reason})"


# --------------------------------------------------------------------------- resolution


def _parents(folder: Path) -> list[Path]:
    folder = folder.resolve()
    return [folder, *folder.parents]


def _ros_package_path() -> list[str]:
    return [d for d in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if d]


def resolve_mesh(uri: str, urdf: str | os.PathLike, package_dirs=()) -> Resolution:
    """The file a URDF mesh ``filename`` names (see the module's docstring for the order);
    ``path`` None when no candidate exists."""
    base = Path(urdf).resolve().parent
    if uri.startswith("package://"):
        name, _, rest = uri[len("package://") :].partition("/")
        candidates: list[tuple[Path, str]] = [(Path(d) / name, "given") for d in package_dirs]
        candidates += [(Path(d) / name, "ROS_PACKAGE_PATH") for d in _ros_package_path()]
        for parent in _parents(base):
            if parent.name == name:
                candidates.append((parent, "parent"))
            candidates.append((parent / name, "parent"))
        for root, how in candidates:
            if (root / rest).is_file():
                return Resolution(uri, (root / rest).resolve(), name, root.resolve(), how)
        for parent in _parents(base):
            if (parent / rest).is_file():
                return Resolution(uri, (parent / rest).resolve(), name, parent, "contents")
        found = next((root for root, _ in candidates if root.is_dir()), None)
        how = next((h for root, h in candidates if root.is_dir()), None)
        return Resolution(uri, None, name, found.resolve() if found else None, how)
    text = uri[len("file://") :] if uri.startswith("file://") else uri
    path = Path(text) if Path(text).is_absolute() else base / text
    return Resolution(uri, path.resolve() if path.is_file() else None)


def _unreadable(path: Path, scale: np.ndarray, loader) -> str | None:
    """Why a mesh file cannot be read (None: it can), as coal's ``loader`` tells it (a
    CachedMeshLoader: Pinocchio's parser reuses what it loaded)."""
    if not os.access(path, os.R_OK):
        return "no read permission"
    try:
        with contextlib.redirect_stderr(io.StringIO()):
            loader.load(str(path), scale)
    except Exception as exc:  # noqa: BLE001 - assimp raises whatever it raises
        return str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    return None


# --------------------------------------------------------------------------- the copy


def _xyz(element, attr: str = "xyz") -> np.ndarray:
    origin = element.find("origin") if element is not None else None
    if origin is None or not origin.get(attr):
        return np.zeros(3)
    return np.array([float(x) for x in origin.get(attr).split()])


def _stand_in(visual, link, root, radius: float) -> None:
    """Replace ``visual``'s mesh by a box from ``link``'s origin to its child joints'."""
    name = link.get("name")
    ends = [np.zeros(3)]
    ends += [
        _xyz(j)
        for j in root.iter("joint")
        if j.find("parent") is not None and j.find("parent").get("link") == name
    ]
    ends = np.array(ends)
    lo, hi = ends.min(axis=0) - radius, ends.max(axis=0) + radius
    for child in list(visual):
        if child.tag in ("origin", "geometry", "material"):
            visual.remove(child)
    centre, size = 0.5 * (lo + hi), hi - lo
    ET.SubElement(visual, "origin", xyz=" ".join(f"{x:.9g}" for x in centre), rpy="0 0 0")
    geometry = ET.SubElement(visual, "geometry")
    ET.SubElement(geometry, "box", size=" ".join(f"{x:.9g}" for x in size))
    material = ET.SubElement(visual, "material", name=STAND_IN_MATERIAL)
    ET.SubElement(material, "color", rgba=" ".join(f"{x:g}" for x in STAND_IN_RGBA))


def _stand_in_radius(root) -> float:
    """Half the thickness of a stand-in box [m]: 3 % of the joints' total offset."""
    reach = sum(float(np.linalg.norm(_xyz(j))) for j in root.iter("joint"))
    return float(np.clip(0.03 * reach, 0.01, 0.05))


def build_visual_model(model: pin.Model, urdf: str | os.PathLike, package_dirs=()):
    """(GeometryModel of the URDF's visuals, :class:`VisualReport`): every mesh that
    resolves and reads is loaded, every other one is a stand-in box. Raises what
    Pinocchio raises for a URDF it cannot parse."""
    urdf = Path(urdf)
    report = VisualReport(urdf=urdf, package_dirs=tuple(map(str, package_dirs)))
    root = ET.parse(urdf).getroot()
    radius = _stand_in_radius(root)
    loader = coal.CachedMeshLoader()
    for link in root.iter("link"):
        for visual in link.findall("visual"):
            mesh = visual.find("geometry/mesh")
            if mesh is None or not mesh.get("filename"):
                continue
            res = resolve_mesh(mesh.get("filename"), urdf, package_dirs)
            scale = np.array([float(x) for x in (mesh.get("scale") or "1 1 1").split()])
            why = "not found" if res.path is None else _unreadable(res.path, scale, loader)
            if why is None:
                mesh.set("filename", str(res.path))
                report.loaded[res.uri] = res.path
            else:
                report.missing.append(MissingMesh(link.get("name"), res.uri, why, res))
                _stand_in(visual, link, root, radius)
    text = ET.tostring(root, encoding="unicode")
    gmodel = pin.buildGeomFromUrdfString(model, text, pin.GeometryType.VISUAL, mesh_loader=loader)
    return gmodel, report


def load_visuals(model: pin.Model, urdf, package_dirs=(), label: str = "arm"):
    """The URDF's visual GeometryModel (:func:`build_visual_model`), warning
    (:class:`MeshWarning`) one line per package with missing meshes; None when the URDF's
    visuals cannot be parsed at all (dynamics do not need them)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            gmodel, report = build_visual_model(model, urdf, package_dirs)
    except (RuntimeError, ValueError, ET.ParseError):
        return None
    for line in report.messages(label):
        warnings.warn(line, MeshWarning, stacklevel=2)
    return gmodel
