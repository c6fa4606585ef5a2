"""The Meshcat scene of an arm, as Pinocchio's own visual layer draws it.

``pinocchio.visualize.MeshcatVisualizer`` draws into a ``meshcat.Visualizer`` whose window
is a :class:`Recorder`: nothing is started or connected, every command meshcat would send
its server is kept (``command.lower()``, the dict the server forwards to the browser).
Pinocchio loads the primitives, the STL / OBJ / Collada meshes (Collada textures as data
URIs), their colours, and places each geometry at the node ``<root>/visuals/<name>`` at
oMg times its mesh scale. What it lacks is kept here: the ghost (the arm again, translucent
green, at the reference), the end-effector and reference paths, the page's background and
a stick figure for an arm with no drawable visuals. The static page
(:mod:`dobac_pin.viz.playback`) and the live viewer (:mod:`dobac_pin.viz.live`) draw the
same scene::

    /meshcat/robot/visuals/<geometry>  the arm: placement oMg . diag(meshScale)
    /meshcat/ghost/visuals/<geometry>  the same geometries at the reference configuration
    /meshcat/paths/end_effector        line through the tool frame's positions
    /meshcat/paths/reference           line through the tool frame's reference positions

meshcat draws its UUIDs at random (uuid1): :func:`stable_uuids` replaces them, so the
same arm and run give the same commands, byte for byte.
"""

from __future__ import annotations

import uuid
import warnings
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

from ..control.registry import ALIASES, REGISTRY
from ..model.arm import Arm
from ..model.meshes import load_visuals

with warnings.catch_warnings():  # meshcat imports pyzmq's deprecated eventloop
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat
    import meshcat.geometry as mg
    from meshcat.commands import SetObject, SetProperty, SetTransform
    from meshcat.path import Path as MeshcatPath
    from pinocchio.visualize import MeshcatVisualizer

ROBOT = "/meshcat/robot"
GHOST = "/meshcat/ghost"
PATHS = "/meshcat/paths"
GHOST_COLOR = 0x2CA02C  # the reference: green, translucent
GHOST_OPACITY = 0.3
REFERENCE_COLOR = 0x2CA02C
EE_COLOR = 0x9467BD  # a run whose controller has no colour of its own
MAX_PATH_POINTS = 4000
GRID = "/Grid"  # meshcat's floor: a GridHelper of 40 x 40 cells of 0.5 m, 10 m each side of 0
GRID_HALF = 10.0  # [m] the half-size of meshcat's /Grid, unscaled
GRID_HALVES = (0.5, 1.0, 2.0, 5.0, 10.0)  # [m] half-sizes drawn: cells of a 40th of the width
HANGING = 0.25  # an arm reaching below its base by more than this share of its reach hangs
_UUID_NS = uuid.UUID("5f0c8f0e-7d1b-4a53-9d55-0b3c1a7f5e21")


# --------------------------------------------------------------------------- commands


class Recorder:
    """A meshcat window that keeps the commands instead of sending them to a server."""

    def __init__(self) -> None:
        self.commands: list[dict] = []

    def send(self, command) -> None:
        self.commands.append(command.lower())

    def take(self) -> list[dict]:
        """The commands recorded since the last call."""
        out, self.commands = self.commands, []
        return out


def stable_uuid(*parts: str) -> str:
    """A UUID fixed by its parts: the same arm and run give the same page, byte for byte."""
    return str(uuid.uuid5(_UUID_NS, "/".join(parts)))


def stable_uuids(command: dict) -> dict:
    """``command`` with each UUID it defines replaced, everywhere it is referred to, by one
    fixed by the command's path and the UUID's rank in it. meshcat's deprecated
    ``_meshfile`` geometry type (its STL and OBJ files) becomes ``_meshfile_geometry``,
    which its viewer would otherwise rename with a console warning."""
    found: dict[str, str] = {}

    def collect(x) -> None:
        if isinstance(x, dict):
            key = x.get("uuid")
            if isinstance(key, str) and key not in found:
                found[key] = stable_uuid(command.get("path", ""), str(len(found)))
            for v in x.values():
                collect(v)
        elif isinstance(x, list):
            for v in x:
                collect(v)

    def replace(x):
        if isinstance(x, dict):
            out = {k: replace(v) for k, v in x.items()}
            if out.get("type") == "_meshfile":
                out["type"] = "_meshfile_geometry"
            return out
        if isinstance(x, list):
            return [replace(v) for v in x]
        if isinstance(x, str):
            return found.get(x, x)
        return x

    collect(command)
    return replace(command)


def _path(path: str) -> MeshcatPath:
    return MeshcatPath().append(path)


def set_object(path: str, obj) -> dict:
    """``set_object`` of a meshcat object at ``path`` (stable UUIDs)."""
    return stable_uuids(SetObject(obj, path=_path(path)).lower())


def set_transform(path: str, matrix: np.ndarray) -> dict:
    return SetTransform(np.asarray(matrix, dtype=float), _path(path)).lower()


def set_property(path: str, prop: str, value) -> dict:
    return SetProperty(prop, value, _path(path)).lower()


def rerooted(path: str, root: str) -> str:
    """A node path under ROBOT moved under ``root`` (ROBOT or GHOST)."""
    return root + path[len(ROBOT) :]


# --------------------------------------------------------------------------- the arm


def visual_model(arm: Arm):
    """The arm's visual GeometryModel; built from its URDF when the arm was loaded without
    one (``load_builtin``, ``load_urdf``); None when there is none to be had."""
    if arm.visual_model is not None:
        return arm.visual_model
    if arm.urdf and Path(arm.urdf).is_file():
        return load_visuals(arm.model, arm.urdf, arm.package_dirs, arm.name)
    return None


def _frame_heights(arm: Arm, q: np.ndarray) -> np.ndarray:
    """The heights [m] of the world origin (the base), every joint and every frame at q."""
    data = arm.model.createData()
    pin.framesForwardKinematics(arm.model, data, q)
    heights = [0.0] + [f.translation[2] for f in data.oMf] + [m.translation[2] for m in data.oMi]
    return np.array(heights)


def _rgba(color: int) -> np.ndarray:
    return np.array([(color >> 16) & 255, (color >> 8) & 255, color & 255, 255]) / 255.0


def stick_figure(arm: Arm) -> pin.GeometryModel:
    """Spheres at the joints, cylinders between them and a sphere at the tool frame: the
    visuals of an arm that has none to draw."""
    model = arm.model
    reach = sum(
        float(np.linalg.norm(model.jointPlacements[j].translation)) for j in range(1, model.njoints)
    )
    radius = max(0.02 * reach, 0.01)
    gmodel = pin.GeometryModel()

    def add(name: str, joint: int, placement: pin.SE3, shape, color: int) -> None:
        obj = pin.GeometryObject(name, joint, placement, shape)
        obj.meshColor = _rgba(color)
        gmodel.addGeometryObject(obj)

    for j in range(1, model.njoints):
        name = model.names[j]
        add(f"{name}_joint", j, pin.SE3.Identity(), coal.Sphere(1.6 * radius), 0x999999)
        d = np.asarray(model.jointPlacements[j].translation, dtype=float)
        length = float(np.linalg.norm(d))
        if length > 1e-9:
            # A cylinder (axis z) along d, from the parent joint's origin to this joint's.
            z = d / length
            x = np.cross(z, [1.0, 0, 0] if abs(z[0]) < 0.9 else [0, 1.0, 0])
            x /= np.linalg.norm(x)
            rotation = np.column_stack([x, np.cross(z, x), z])
            rod = coal.Cylinder(radius, length)
            add(f"{name}_link", int(model.parents[j]), pin.SE3(rotation, 0.5 * d), rod, 0x4477CC)
    frame = model.frames[arm.frame_id(arm.tool_frame)]
    add("tool", int(frame.parentJoint), frame.placement, coal.Sphere(1.3 * radius), 0xE07020)
    return gmodel


class ArmScene:
    """The arm's visuals, loaded by Pinocchio's MeshcatVisualizer into a :class:`Recorder`.

    ``objects``: the ``set_object`` commands of the geometries drawn, at ROBOT (stable
    UUIDs); ``nodes``: their node paths and geometry names; ``geometry_model``: the
    GeometryModel drawn (the arm's visuals, or its :func:`stick_figure`).
    """

    def __init__(self, arm: Arm) -> None:
        self.arm = arm
        gmodel = visual_model(arm)
        drawable = gmodel is not None and gmodel.ngeoms > 0
        skipped = self._load(gmodel) if drawable else []
        if not drawable or not self.nodes:
            self._load(stick_figure(arm))
        if skipped:
            warnings.warn(f"{arm.name}: cannot draw the visuals {'; '.join(skipped)}", stacklevel=2)

    def _load(self, gmodel: pin.GeometryModel) -> list[str]:
        """Load ``gmodel``; returns what could not be drawn (Pinocchio's reason for each)."""
        self._window = Recorder()
        # A Data of its own: never the arm's, which the controller may rely on.
        self._viz = MeshcatVisualizer(self.arm.model, None, gmodel)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            # With a window given, meshcat.Visualizer starts no server and connects to
            # none; initViewer only checks that the Visualizer has a get_image method.
            self._viz.initViewer(viewer=meshcat.Visualizer(window=self._window))
            self._viz.loadViewerModel(rootNodeName=ROBOT.rsplit("/", 1)[1])
        recorded = self._window.take()
        drawn = {c["path"] for c in recorded if c["type"] == "set_object"}
        self.geometry_model = gmodel
        self.objects = [stable_uuids(c) for c in recorded if c["type"] == "set_object"]
        self.nodes: dict[str, str] = {}
        skipped = []
        for obj in gmodel.geometryObjects:
            node = self._viz.viewer[self._viz.getViewerNodeName(obj, pin.GeometryType.VISUAL)]
            if node.path.lower() in drawn:
                self.nodes[node.path.lower()] = obj.name
            else:
                why = [
                    str(w.message).splitlines()[-1] for w in caught if obj.name in str(w.message)
                ]
                skipped.append(f"{obj.name} ({why[0]})" if why else obj.name)
        return skipped

    def lowest_points(self, q: np.ndarray) -> tuple[float, float]:
        """(base, arm): the heights [m] of the lowest point of the base (the world origin
        and the visuals fixed to it) and of the whole arm (its visuals' boxes as drawn,
        its joints and frames) at q."""
        base, arm = [0.0], list(_frame_heights(self.arm, q))
        objects = {g.name: g for g in self.geometry_model.geometryObjects}
        for path, M in self.placements(q).items():
            obj = objects[self.nodes[path]]
            obj.geometry.computeLocalAABB()
            box = obj.geometry.aabb_local
            lo, hi = np.asarray(box.min_), np.asarray(box.max_)
            corners = np.array(
                [
                    [x, y, w, 1.0]
                    for x in (lo[0], hi[0])
                    for y in (lo[1], hi[1])
                    for w in (lo[2], hi[2])
                ]
            )
            z = float((corners @ M.T)[:, 2].min())
            arm.append(z)
            if obj.parentJoint == 0:
                base.append(z)
        return float(min(base)), float(min(arm))

    def reach(self) -> float:
        """The sum of the joints' offsets [m]: how far the arm can reach, at most."""
        return sum(float(np.linalg.norm(p.translation)) for p in self.arm.model.jointPlacements)

    def floor_height(self, q: np.ndarray | None = None) -> float:
        """Where the floor goes [m]: under the base, at its lowest point, unless the arm
        hangs below it at q (home by default) by more than :data:`HANGING` of its reach
        (a ceiling or wall mount): then under the arm's lowest point."""
        base, arm = self.lowest_points(self.arm.q_home if q is None else q)
        return arm if arm < base - HANGING * self.reach() else base

    def floor_commands(self, q: np.ndarray | None = None) -> list[dict]:
        """meshcat's /Grid at :meth:`floor_height` and scaled to the arm's reach (a 20 m
        grid whose lines pass behind the camera is drawn by some WebGL implementations as
        a band of lines above the arm)."""
        half = next((h for h in GRID_HALVES if h >= 1.2 * self.reach()), GRID_HALF)
        matrix = np.diag([half / GRID_HALF, half / GRID_HALF, 1.0, 1.0])
        matrix[2, 3] = self.floor_height(q)
        return [set_transform(GRID, matrix)]

    def placements(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """{node path at ROBOT: 4x4 placement} at configuration q, as Pinocchio's
        ``display(q)`` sets them: oMg . diag(meshScale)."""
        self._viz.display(q)
        return {
            c["path"]: np.reshape(c["matrix"], (4, 4)).T
            for c in self._window.take()
            if c["type"] == "set_transform" and c["path"] in self.nodes
        }

    def transforms(self, root: str, q: np.ndarray) -> list[dict]:
        """The ``set_transform`` commands that put the arm under ``root`` at q."""
        return [set_transform(rerooted(p, root), M) for p, M in self.placements(q).items()]

    def ghost_pairs(self) -> list[list[str]]:
        """[robot node, ghost node] of each geometry: the page clones the first into the
        second (the meshes are stored once)."""
        return [[p, rerooted(p, GHOST)] for p in self.nodes]

    def ghost_objects(self) -> list[dict]:
        """The ``set_object`` commands of the ghost (for a viewer that cannot clone): the
        robot's objects at GHOST in translucent green. A Collada object (which keeps its
        file's materials) becomes a mesh of the same file's geometry."""
        material = mg.MeshPhongMaterial(
            color=GHOST_COLOR, opacity=GHOST_OPACITY, transparent=True, depthWrite=False
        ).lower(None)
        out = []
        for cmd in self.objects:
            obj = cmd["object"]
            inner, geometries = obj["object"], obj["geometries"]
            if inner["type"] == "_meshfile_object":
                geometry = {
                    "uuid": inner["uuid"] + "-g",
                    "type": "_meshfile_geometry",
                    "format": inner["format"],
                    "data": inner["data"],
                }
                inner = {**inner, "type": "Mesh", "geometry": geometry["uuid"]}
                for key in ("format", "data", "resources"):
                    inner.pop(key, None)
                geometries = [geometry]
            if inner["type"] == "Mesh":
                inner = {**inner, "material": material["uuid"]}
                obj = {**obj, "geometries": geometries, "materials": [material], "object": inner}
            ghost = {**cmd, "path": rerooted(cmd["path"], GHOST), "object": obj}
            out.append(stable_uuids(ghost))
        return out


def style_commands() -> list[dict]:
    """A light background, so that a dark arm and a translucent ghost both stand out."""
    # Meshcat's gradient texture renders black in some WebGL implementations: hide it and
    # let the page's own CSS gradient show through the transparent canvas.
    return [set_property("/Background", "visible", False)]


# --------------------------------------------------------------------------- the paths


def path_color(controller: str) -> int:
    """The end-effector path's colour: the controller's colour in the figures (its
    registry entry's), EE_COLOR for a run of no registered controller."""
    entry = REGISTRY.get(ALIASES.get(controller, controller))
    return EE_COLOR if entry is None else int(entry.color.lstrip("#"), 16)


def path_indices(n: int, limit: int = MAX_PATH_POINTS) -> np.ndarray:
    """At most ``limit`` sample indices, evenly spread over n, first and last included."""
    if n <= limit:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, limit).round().astype(int))


def tool_positions(
    arm: Arm, qs: np.ndarray, data: pin.Data | None = None, frame: str | None = None
) -> np.ndarray:
    """(n, 3) world positions of the tool frame (or ``frame``) along configurations qs (in
    a ``data`` of its own, a new one if not given: never the arm's)."""
    data = data if data is not None else arm.model.createData()
    fid = arm.frame_id(arm.tool_frame if frame is None else frame)
    out = np.empty((len(qs), 3))
    for k, q in enumerate(qs):
        pin.framesForwardKinematics(arm.model, data, q)
        out[k] = data.oMf[fid].translation
    return out


def line_command(path: str, points: np.ndarray, color: int, linewidth: float = 2.0) -> dict:
    """``set_object`` of a polyline through ``points`` (n, 3) at ``path``."""
    geometry = mg.PointsGeometry(np.ascontiguousarray(np.asarray(points, dtype=np.float32).T))
    return set_object(
        path, mg.Line(geometry, mg.LineBasicMaterial(color=color, linewidth=linewidth))
    )


def end_effector_path(points: np.ndarray, color: int) -> dict:
    """The line through the tool frame's positions (n, 3)."""
    return line_command(f"{PATHS}/end_effector", points, color)


def reference_path(points: np.ndarray) -> dict:
    """The line through the tool frame's reference positions (n, 3)."""
    return line_command(f"{PATHS}/reference", points, REFERENCE_COLOR)
