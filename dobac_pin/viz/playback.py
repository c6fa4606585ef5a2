"""Static browser playback: a saved run as one self-contained Meshcat HTML file.

The page is Meshcat's own viewer (its JavaScript bundle inlined) fed with the commands a
Meshcat server would send it: the arm's visuals (URDF primitives, or the mesh files
themselves, embedded), a translucent ghost at the reference configuration, the
end-effector and reference paths as lines, a camera placed from the arm's size, and one
``set_animation`` whose tracks are the links' placements from Pinocchio's forward
kinematics, decimated to ``fps``. No server is started and the page fetches nothing: each
command is the msgpack blob meshcat's server would send, gzip-compressed and base64-encoded
in the page, inflated there by the browser's DecompressionStream and handed to the viewer.
The ghost shares the robot's geometries (cloned in the page), so meshes are stored once.

The scene layout (shared with :mod:`dobac_pin.live`)::

    /meshcat/robot/<joint>            placement oMi of each joint carrying visuals
    /meshcat/robot/<joint>/<geometry> fixed placement joint -> geometry (mesh scale included)
    /meshcat/ghost/...                the same, at the reference configuration
    /meshcat/paths/end_effector       line through the tool frame's positions
    /meshcat/paths/reference          line through the tool frame's reference positions
"""

from __future__ import annotations

import base64
import gzip
import html
import importlib.util
import json
import math
import uuid
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import umsgpack

from ..control.registry import ALIASES
from ..exceptions import ConfigError, ModelError
from ..io import write_atomic
from ..model.arm import Arm
from ..sim.result import SimulationResult

ROBOT = "/meshcat/robot"
GHOST = "/meshcat/ghost"
PATHS = "/meshcat/paths"
GHOST_COLOR = 0x2CA02C  # the reference: green, translucent
GHOST_OPACITY = 0.3
REFERENCE_COLOR = 0x2CA02C
PATH_COLORS = {"controller1": 0x1F77B4, "controller2": 0xD62728, "pd": 0x7F7F7F, "oracle": 0x2CA02C}
EE_COLOR = 0x9467BD  # a run whose controller has no colour of its own
FOV = 75.0  # [deg] vertical field of view of Meshcat's default camera
MAX_PATH_POINTS = 4000
_UUID_NS = uuid.UUID("5f0c8f0e-7d1b-4a53-9d55-0b3c1a7f5e21")


# --------------------------------------------------------------------------- the scene


@dataclass
class Visual:
    """One visual of the arm: a three.js object fixed in the frame of a joint."""

    name: str  # node name under /meshcat/robot/<joint>
    joint: int  # parent joint id (0: the fixed base)
    placement: np.ndarray  # (4, 4) joint -> object, mesh scale included
    geometry: dict  # three.js geometry JSON (a primitive or a "_meshfile_geometry")
    color: int  # 0xRRGGBB
    opacity: float = 1.0
    native: dict | None = None  # a "_meshfile_object" keeping the file's own materials
    source: str = ""  # the mesh file it came from, if any


def stable_uuid(*parts: str) -> str:
    """A UUID fixed by its parts: the same arm and run give the same page, byte for byte."""
    return str(uuid.uuid5(_UUID_NS, "/".join(parts)))


def _color_int(rgba) -> int:
    r, g, b = (int(round(255 * min(max(float(c), 0.0), 1.0))) for c in rgba[:3])
    return (r << 16) | (g << 8) | b


def _node_name(name: str) -> str:
    return name.replace("/", "_") or "_"


def _column_major(matrix: np.ndarray) -> list[float]:
    """A 4x4 matrix as three.js ``Matrix4.fromArray`` reads it."""
    return [float(x) for x in np.asarray(matrix, dtype=float).T.flatten()]


_Y_TO_Z = np.array(
    [[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]]
)  # three.js y-axis -> z


def _primitive(geom, key: str) -> tuple[dict, np.ndarray] | None:
    """three.js JSON of a coal primitive and its intrinsic transform (axis along z)."""
    import coal

    eye = np.eye(4)
    if isinstance(geom, coal.Box):
        w, h, d = (2.0 * float(x) for x in geom.halfSide)
        return {"uuid": key, "type": "BoxGeometry", "width": w, "height": h, "depth": d}, eye
    if isinstance(geom, coal.Sphere):
        return {
            "uuid": key,
            "type": "SphereGeometry",
            "radius": float(geom.radius),
            "widthSegments": 32,
            "heightSegments": 16,
        }, eye
    if isinstance(geom, coal.Ellipsoid):
        sphere = {
            "uuid": key,
            "type": "SphereGeometry",
            "radius": 1.0,
            "widthSegments": 32,
            "heightSegments": 16,
        }
        return sphere, np.diag([*map(float, geom.radii), 1.0])
    if isinstance(geom, coal.Cylinder):
        r, h = float(geom.radius), 2.0 * float(geom.halfLength)
        return {
            "uuid": key,
            "type": "CylinderGeometry",
            "radiusTop": r,
            "radiusBottom": r,
            "height": h,
            "radialSegments": 48,
        }, _Y_TO_Z
    if isinstance(geom, coal.Cone):
        r, h = float(geom.radius), 2.0 * float(geom.halfLength)
        return {
            "uuid": key,
            "type": "CylinderGeometry",
            "radiusTop": 0.0,
            "radiusBottom": r,
            "height": h,
            "radialSegments": 48,
        }, _Y_TO_Z
    if isinstance(geom, coal.Capsule):
        from pinocchio.visualize.meshcat_visualizer import createCapsule

        mesh = createCapsule(2.0 * float(geom.halfLength), float(geom.radius))  # axis along z
        return _buffer_geometry(key, mesh.vertices, mesh.faces), eye
    return None


def _triangles(geom, key: str) -> dict | None:
    """three.js BufferGeometry JSON of a coal mesh (vertices already scaled by coal)."""
    import coal

    if isinstance(geom, coal.BVHModelBase) and geom.num_tris > 0:
        vertices = np.asarray(geom.vertices())
        faces = [list(geom.tri_indices(k)) for k in range(geom.num_tris)]
    elif isinstance(geom, coal.ConvexBase) and geom.num_polygons > 0:
        vertices = np.asarray(geom.points())
        faces = [list(geom.polygons(k))[:3] for k in range(geom.num_polygons)]
    else:
        return None
    return _buffer_geometry(key, vertices, faces)


def _buffer_geometry(key: str, vertices, faces) -> dict:
    """three.js indexed BufferGeometry JSON; typed arrays as msgpack extensions, as meshcat's
    own ``TriangularMeshGeometry`` packs them."""
    v = np.ascontiguousarray(vertices, dtype=np.float32).reshape(-1, 3)
    f = np.ascontiguousarray(faces, dtype=np.uint32).reshape(-1)
    return {
        "uuid": key,
        "type": "BufferGeometry",
        "data": {
            "attributes": {
                "position": {
                    "itemSize": 3,
                    "type": "Float32Array",
                    "normalized": False,
                    "array": umsgpack.Ext(0x17, v.tobytes()),
                }
            },
            "index": {
                "itemSize": 1,
                "type": "Uint32Array",
                "normalized": False,
                "array": umsgpack.Ext(0x16, f.tobytes()),
            },
        },
    }


_MIME = {
    ".png": "image/png",
    ".jpg": "image/jpeg",
    ".jpeg": "image/jpeg",
    ".gif": "image/gif",
    ".bmp": "image/bmp",
    ".tga": "image/x-tga",
    ".tif": "image/tiff",
    ".tiff": "image/tiff",
}


def _dae_textures(path: Path) -> dict[str, str]:
    """The images a Collada file refers to, as data URIs keyed by the name it uses."""
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ModelError(f"{path} is not a readable Collada file: {exc}") from exc
    out = {}
    for el in root.iter():
        if (
            el.tag.endswith("init_from")
            and el.text
            and Path(el.text.strip()).suffix.lower() in _MIME
        ):
            name = el.text.strip()
            file = Path(name[7:] if name.startswith("file://") else name)
            file = file if file.is_absolute() else path.parent / file
            if file.is_file():
                data = base64.b64encode(file.read_bytes()).decode("ascii")
                out[name] = f"data:{_MIME[file.suffix.lower()]};base64,{data}"
    return out


def _mesh_file(obj: pin.GeometryObject, key: str) -> tuple[dict, dict | None] | None:
    """(geometry JSON, native object JSON or None) of a .dae / .stl / .obj mesh file."""
    path = Path(obj.meshPath)
    ext = path.suffix.lower()
    if ext not in (".dae", ".stl", ".obj") or not path.is_file():
        return None
    if ext == ".stl":
        data = umsgpack.Ext(0x12, path.read_bytes())  # a Uint8Array in the page
    else:
        data = path.read_text(encoding="utf-8", errors="replace")
    geometry = {"uuid": key, "type": "_meshfile_geometry", "format": ext[1:], "data": data}
    native = None
    if ext == ".dae" and not obj.overrideMaterial:
        native = {
            "uuid": key + "-object",
            "type": "_meshfile_object",
            "format": "dae",
            "data": data,
            "resources": _dae_textures(path),
        }
    return geometry, native


def _stick_figure(arm: Arm) -> list[Visual]:
    """Spheres at the joints and cylinders between them: an arm with no visuals loaded."""
    model = arm.model
    data = model.createData()
    pin.forwardKinematics(model, data, arm.q_home)
    reach = sum(
        float(np.linalg.norm(model.jointPlacements[j].translation)) for j in range(1, model.njoints)
    )
    radius = max(0.02 * reach, 0.01)
    visuals = []
    for j in range(1, model.njoints):
        name = _node_name(model.names[j])
        sphere = {
            "uuid": stable_uuid("stick", name, "joint"),
            "type": "SphereGeometry",
            "radius": 1.6 * radius,
            "widthSegments": 24,
            "heightSegments": 12,
        }
        visuals.append(Visual(f"{name}_joint", j, np.eye(4), sphere, 0x999999))
        d = np.asarray(model.jointPlacements[j].translation, dtype=float)
        length = float(np.linalg.norm(d))
        if length > 1e-9:
            # A cylinder along d from the parent joint's origin to this joint's.
            z = d / length
            x = np.cross(z, [1.0, 0, 0] if abs(z[0]) < 0.9 else [0, 1.0, 0])
            x /= np.linalg.norm(x)
            T = np.eye(4)
            T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
            T[:3, 3] = 0.5 * d
            rod = {
                "uuid": stable_uuid("stick", name, "rod"),
                "type": "CylinderGeometry",
                "radiusTop": radius,
                "radiusBottom": radius,
                "height": length,
                "radialSegments": 24,
            }
            visuals.append(
                Visual(f"{name}_link", int(model.parents[j]), T @ _Y_TO_Z, rod, 0x4477CC)
            )
    fid = arm.frame_id(arm.tool_frame)
    frame = model.frames[fid]
    tip = {
        "uuid": stable_uuid("stick", "tool"),
        "type": "SphereGeometry",
        "radius": 1.3 * radius,
        "widthSegments": 24,
        "heightSegments": 12,
    }
    visuals.append(
        Visual("tool", int(frame.parentJoint), frame.placement.homogeneous, tip, 0xE07020)
    )
    return visuals


def visual_model(arm: Arm):
    """The arm's visual GeometryModel; built from its URDF when the arm was loaded without
    one (``load_builtin``, ``load_urdf``); None when there is none to be had."""
    if arm.visual_model is not None:
        return arm.visual_model
    if arm.urdf and Path(arm.urdf).is_file():
        dirs = [str(Path(arm.urdf).parent), *arm.package_dirs]
        try:
            return pin.buildGeomFromUrdf(
                arm.model, arm.urdf, pin.GeometryType.VISUAL, package_dirs=dirs
            )
        except (RuntimeError, ValueError):
            return None
    return None


def robot_visuals(arm: Arm) -> list[Visual]:
    """The arm's visuals as three.js objects: primitives, embedded mesh files, or (with no
    visual model, or none of its geometries drawable) a stick figure of the kinematic tree."""
    visuals: list[Visual] = []
    gmodel = visual_model(arm)
    skipped = []
    for obj in getattr(gmodel, "geometryObjects", []):
        key = stable_uuid(arm.name, obj.name)
        scale = np.diag([*map(float, obj.meshScale), 1.0])
        native = None
        source = ""
        found = _mesh_file(obj, key)
        if found is not None:
            geometry, native = found
            intrinsic = scale  # three.js loads the file unscaled
            source = obj.meshPath
        elif (prim := _primitive(obj.geometry, key)) is not None:
            geometry, intrinsic = prim
        elif (tri := _triangles(obj.geometry, key)) is not None:
            geometry, intrinsic = tri, np.eye(4)  # coal already applied the mesh scale
            source = obj.meshPath
        else:
            skipped.append(obj.name)
            continue
        rgba = np.asarray(obj.meshColor, dtype=float)
        visuals.append(
            Visual(
                _node_name(obj.name),
                int(obj.parentJoint),
                obj.placement.homogeneous @ intrinsic,
                geometry,
                _color_int(rgba),
                float(rgba[3]),
                native,
                source,
            )
        )
    if skipped:
        warnings.warn(f"{arm.name}: cannot draw the visuals {', '.join(skipped)}", stacklevel=2)
    return visuals or _stick_figure(arm)


def _phong(key: str, color: int, opacity: float = 1.0, ghost: bool = False) -> dict:
    transparent = ghost or opacity < 1.0
    material = {
        "uuid": key,
        "type": "MeshPhongMaterial",
        "color": color,
        "side": 2,
        "transparent": transparent,
        "opacity": opacity,
        "shininess": 30,
    }
    if ghost:
        material["depthWrite"] = False
    return material


def object_json(visual: Visual, root: str, ghost: bool = False) -> dict:
    """The three.js object JSON of ``set_object`` for one visual.

    A Collada file keeps its own materials (``_meshfile_object``) unless it is drawn as the
    ghost; everything else is a Mesh of the geometry with a Phong material.
    """
    key = stable_uuid(root, visual.name, visual.geometry["uuid"])
    if visual.native is not None and not ghost:
        return {
            "metadata": {"version": 4.5, "type": "Object"},
            "geometries": [],
            "materials": [],
            "object": {**visual.native, "uuid": key},
        }
    geometry = {**visual.geometry, "uuid": key + "-g"}
    material = (
        _phong(key + "-m", GHOST_COLOR, GHOST_OPACITY, ghost=True)
        if ghost
        else _phong(key + "-m", visual.color, visual.opacity)
    )
    return {
        "metadata": {"version": 4.5, "type": "Object"},
        "geometries": [geometry],
        "materials": [material],
        "object": {
            "uuid": key,
            "type": "Mesh",
            "geometry": geometry["uuid"],
            "material": material["uuid"],
            "matrix": _column_major(np.eye(4)),
        },
    }


def joint_nodes(arm: Arm, visuals: list[Visual]) -> list[int]:
    """The joints that carry a visual, in model order (0 is the fixed base)."""
    return sorted({v.joint for v in visuals})


def joint_path(arm: Arm, root: str, joint: int) -> str:
    return f"{root}/{_node_name(arm.model.names[joint])}"


def visual_path(arm: Arm, root: str, visual: Visual) -> str:
    return f"{joint_path(arm, root, visual.joint)}/{visual.name}"


def set_object(path: str, obj: dict) -> dict:
    return {"type": "set_object", "path": path, "object": obj}


def set_transform(path: str, matrix: np.ndarray) -> dict:
    return {"type": "set_transform", "path": path, "matrix": _column_major(matrix)}


def set_property(path: str, prop: str, value) -> dict:
    return {"type": "set_property", "path": path, "property": prop, "value": value}


def arm_commands(
    arm: Arm, visuals: list[Visual], root: str, ghost: bool = False, objects: bool = True
) -> list[dict]:
    """``set_object`` of every visual (unless ``objects`` is False) and its fixed placement."""
    cmds = []
    for v in visuals:
        path = visual_path(arm, root, v)
        if objects:
            cmds.append(set_object(path, object_json(v, root, ghost)))
        cmds.append(set_transform(path, v.placement))
    return cmds


def joint_placements(
    arm: Arm, q: np.ndarray, joints: list[int], data: pin.Data | None = None
) -> list[np.ndarray]:
    """oMi (4x4) of each of ``joints`` at configuration q (forward kinematics).

    In a ``data`` of its own (a new one if not given): never the arm's ``data``, which
    the controller computing from the same Arm may rely on.
    """
    data = data if data is not None else arm.model.createData()
    pin.forwardKinematics(arm.model, data, q)
    return [data.oMi[j].homogeneous for j in joints]


def tool_positions(arm: Arm, qs: np.ndarray, data: pin.Data | None = None) -> np.ndarray:
    """(n, 3) world positions of the tool frame along configurations qs."""
    data = data if data is not None else arm.model.createData()
    fid = arm.frame_id(arm.tool_frame)
    out = np.empty((len(qs), 3))
    for k, q in enumerate(qs):
        pin.framesForwardKinematics(arm.model, data, q)
        out[k] = data.oMf[fid].translation
    return out


def line_object(key: str, points: np.ndarray, color: int, linewidth: float = 2.0) -> dict:
    """three.js JSON of a polyline through ``points`` (n, 3)."""
    pts = np.ascontiguousarray(points, dtype=np.float32)
    geometry = {
        "uuid": key + "-g",
        "type": "BufferGeometry",
        "data": {
            "attributes": {
                "position": {
                    "itemSize": 3,
                    "type": "Float32Array",
                    "normalized": False,
                    "array": umsgpack.Ext(0x17, pts.tobytes()),
                }
            }
        },
    }
    material = {
        "uuid": key + "-m",
        "type": "LineBasicMaterial",
        "color": color,
        "linewidth": linewidth,
        "transparent": False,
        "opacity": 1.0,
    }
    return {
        "metadata": {"version": 4.5, "type": "Object"},
        "geometries": [geometry],
        "materials": [material],
        "object": {
            "uuid": key,
            "type": "Line",
            "geometry": geometry["uuid"],
            "material": material["uuid"],
            "matrix": _column_major(np.eye(4)),
        },
    }


def arm_points(arm: Arm, qs: np.ndarray, count: int = 60) -> np.ndarray:
    """(m, 3) positions of the base, every joint and every frame over (up to ``count`` of)
    the configurations qs: the points the camera must hold in view."""
    model = arm.model
    data = model.createData()
    pts = [np.zeros(3)]
    for q in qs[:: max(1, len(qs) // count)]:
        pin.framesForwardKinematics(model, data, q)
        pts += [data.oMi[j].translation.copy() for j in range(model.njoints)]
        pts += [f.translation.copy() for f in data.oMf]
    return np.array(pts)


def reach_points(arm: Arm) -> np.ndarray:
    """Corners of the box the arm can reach, at most (sum of its joint offsets), around
    its home pose: for a camera that must hold an arm whose motion is not known yet."""
    home = arm_points(arm, np.asarray([arm.q_home]))
    reach = 0.7 * sum(float(np.linalg.norm(p.translation)) for p in arm.model.jointPlacements)
    lo = np.minimum(home.min(axis=0), [-reach, -reach, 0.0])
    hi = np.maximum(home.max(axis=0), [reach, reach, reach])
    return np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )


CAMERA_DIRECTION = (0.9, -1.3, 1.2)  # from the target towards the camera: front right, above


def camera_fit(
    points: np.ndarray,
    direction=CAMERA_DIRECTION,
    fill: float = 0.8,
    padding: float = 0.05,
    target=None,
) -> tuple[np.ndarray, float]:
    """Target (the points' box centre, unless given) and the distance [m] from which,
    looking at it along -direction, every point lies within ``fill`` of the half field of
    view (the vertical one, used for both axes: any landscape window holds it). ``padding``
    [m] pads each point for the links' thickness."""
    d = np.asarray(direction, dtype=float)
    d /= np.linalg.norm(d)
    points = np.asarray(points, dtype=float)
    if target is None:
        target = 0.5 * (points.min(axis=0) + points.max(axis=0))
    target = np.asarray(target, dtype=float)
    right = np.cross(-d, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, -d)
    o = points - target
    half = fill * math.tan(math.radians(FOV) / 2)
    lateral = np.maximum(np.abs(o @ right), np.abs(o @ up)) + padding
    depth = o @ d + padding  # towards the camera
    distance = float(np.max(depth + lateral / half))
    return target, max(distance, float(np.max(depth)) + 0.1, 0.3)


def camera_commands(target: np.ndarray, distance: float, direction=CAMERA_DIRECTION) -> list[dict]:
    """Put Meshcat's default camera ``distance`` [m] from ``target`` along ``direction``.

    The camera node /Cameras/default/rotated cancels the scene root's y-up turn, so the
    camera's position is in three.js world axes: world (x, y, z) is (x, z, -y) there. Its
    orbit controls look at the world origin; the static page moves their target to
    ``target`` (Meshcat 0.3.2 has no command for it), a live tab keeps the origin.
    """
    d = np.asarray(direction, dtype=float)
    d /= np.linalg.norm(d)
    eye = np.asarray(target, dtype=float) + distance * d
    return [
        set_property(
            "/Cameras/default/rotated/<object>",
            "position",
            [float(eye[0]), float(eye[2]), float(-eye[1])],
        )
    ]


def style_commands() -> list[dict]:
    """A light background, so that a dark arm and a translucent ghost both stand out."""
    # Meshcat's gradient texture renders black in some WebGL implementations: hide it and
    # let the page's own CSS gradient show through the transparent canvas.
    return [set_property("/Background", "visible", False)]


# --------------------------------------------------------------------------- the animation


def frame_indices(result: SimulationResult, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Frame times k / fps [s] over the run and the index of the sample nearest each."""
    if not (math.isfinite(fps) and fps > 0):
        raise ConfigError("fps", fps, "must be finite and > 0 [frames/s]")
    if result.n == 0:
        raise ConfigError("result", result.controller or "run", "has no samples to play")
    t = np.asarray(result.t, dtype=float)
    count = int(math.floor((t[-1] - t[0]) * fps + 1e-9)) + 1
    times = t[0] + np.arange(count) / fps
    idx = np.clip(np.searchsorted(t, times), 1, len(t) - 1) if len(t) > 1 else np.zeros(count, int)
    if len(t) > 1:
        idx = np.where(np.abs(t[idx - 1] - times) <= np.abs(t[idx] - times), idx - 1, idx)
    return times, idx.astype(int)


def _tracks(placements: list[list[np.ndarray]]) -> list[dict]:
    """Position and quaternion keyframe tracks, key time in frames, from oMi per frame."""
    pos = {"name": ".position", "type": "vector3", "keys": []}
    quat = {"name": ".quaternion", "type": "quaternion", "keys": []}
    prev = None
    for k, M in enumerate(placements):
        xyzw = pin.Quaternion(M[:3, :3]).normalized().coeffs()
        if prev is not None and float(np.dot(prev, xyzw)) < 0:
            xyzw = -xyzw  # the same rotation, on prev's side: no spin between frames
        prev = xyzw
        pos["keys"].append({"time": k, "value": [float(x) for x in M[:3, 3]]})
        quat["keys"].append({"time": k, "value": [float(x) for x in xyzw]})
    return [pos, quat]


def animation_command(
    arm: Arm, joints: list[int], roots_qs: dict[str, np.ndarray], fps: float, play: bool = True
) -> dict:
    """One ``set_animation``: for each root, the moving joints' placements along its qs."""
    animations = []
    for root, qs in roots_qs.items():
        data = arm.model.createData()
        per_frame = [joint_placements(arm, q, joints, data) for q in qs]
        for i, j in enumerate(joints):
            if j == 0:
                continue  # the fixed base does not move
            clip = {
                "fps": float(fps),
                "name": "default",
                "tracks": _tracks([frame[i] for frame in per_frame]),
            }
            animations.append({"path": joint_path(arm, root, j), "clip": clip})
    return {
        "type": "set_animation",
        "path": "",
        "animations": animations,
        "options": {"play": play, "repetitions": 1},
    }


def path_indices(n: int, limit: int = MAX_PATH_POINTS) -> np.ndarray:
    """At most ``limit`` sample indices, evenly spread over n, first and last included."""
    if n <= limit:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, limit).round().astype(int))


# --------------------------------------------------------------------------- the page


def meshcat_bundle() -> str:
    """Meshcat's viewer bundle (main.min.js), the one its own ``static_html`` inlines."""
    spec = importlib.util.find_spec("meshcat")  # located, not imported (meshcat imports IPython)
    if spec is None or not spec.submodule_search_locations:
        raise ModelError("meshcat is not installed (pip install meshcat)")
    path = Path(list(spec.submodule_search_locations)[0]) / "viewer" / "dist" / "main.min.js"
    text = path.read_text(encoding="utf-8")
    if "</script" in text.lower():  # cannot happen with meshcat 0.3.2; guards the inlining
        raise ModelError(f"{path} cannot be inlined in a <script> element")
    return text


def pack(commands: list[dict]) -> list[str]:
    """Each command as meshcat's server sends it (msgpack), gzip-compressed (a Collada mesh
    shrinks to a third) and base64-encoded for the page, which inflates it with the
    browser's own DecompressionStream."""
    return [
        base64.b64encode(gzip.compress(umsgpack.packb(c), compresslevel=6, mtime=0)).decode("ascii")
        for c in commands
    ]


def _script_json(obj) -> str:
    return json.dumps(obj, separators=(",", ":")).replace("</", "<\\/")


_PAGE = """<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{title}</title>
<style>
body {{ margin: 0; font: 13px/1.4 system-ui, sans-serif; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden;
  background: linear-gradient(#fafafc, #c4cad6); }}
#dobac-legend {{ position: absolute; left: 10px; bottom: 10px; padding: 6px 10px;
  background: rgba(255, 255, 255, 0.85); border-radius: 4px; color: #222; pointer-events: none; }}
#dobac-legend b {{ font-weight: 600; }}
#dobac-legend i {{ display: inline-block; width: 18px; height: 3px; margin: 0 6px 3px 0;
  vertical-align: middle; }}
#dobac-error {{ position: absolute; left: 10px; top: 10px; color: #b00; background: #fff; }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<div id="dobac-legend">{legend}</div>
<script>
{bundle}
</script>
<script id="dobac-playback" type="application/json">{meta}</script>
<script id="dobac-commands" type="application/json">{commands}</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
(function () {{
  "use strict";
  var THREE = MeshCat.THREE;
  var meta = JSON.parse(document.getElementById("dobac-playback").textContent);
  var blobs = JSON.parse(document.getElementById("dobac-commands").textContent);
  function split(path) {{ return path.split("/").filter(function (x) {{ return x.length > 0; }}); }}
  function inflate(b64) {{
    var text = atob(b64), bytes = new Uint8Array(text.length);
    for (var i = 0; i < text.length; i++) bytes[i] = text.charCodeAt(i);
    var stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("gzip"));
    return new Response(stream).arrayBuffer().then(function (b) {{ return new Uint8Array(b); }});
  }}
  function run(list) {{
    return Promise.all(list.map(inflate)).then(function (commands) {{
      commands.forEach(function (c) {{ viewer.handle_command_bytearray(c); }});
    }});
  }}
  // The ghost shares the robot's geometries (no second copy of the meshes in the file).
  function ghost(pairs) {{
    pairs.forEach(function (pair) {{
      var src = viewer.scene_tree.find(split(pair[0]).concat(["<object>"])).object;
      var copy = src.clone();
      copy.material = new THREE.MeshPhongMaterial({{color: meta.ghost.color, transparent: true,
        opacity: meta.ghost.opacity, depthWrite: false, side: THREE.DoubleSide}});
      copy.castShadow = false;
      viewer.scene_tree.find(split(pair[1]).concat(["<object>"])).set_object(copy);
    }});
  }}
  function fail(err) {{
    var box = document.createElement("div");
    box.id = "dobac-error";
    box.textContent = "playback failed to load: " + err;
    document.body.appendChild(box);
    console.error(err);
  }}
  if (typeof DecompressionStream === "undefined") {{
    fail("this browser has no DecompressionStream: open the file in a browser from 2023 on");
    return;
  }}
  run(blobs.objects).then(function () {{
    ghost(meta.ghost.pairs);
    return run(blobs.scene);
  }}).then(function () {{
    var c = meta.camera.target;  // world (x, y, z) is three.js (x, z, -y)
    viewer.controls.target.set(c[0], c[2], -c[1]);
    viewer.controls.update();
    return run([blobs.animation]);
  }}).then(function () {{
    viewer.set_dirty();
    window.dobacReady = true;
  }}).catch(fail);
}})();
</script>
</body>
</html>
"""


def path_color(controller: str) -> int:
    """The end-effector path's colour: the controller's colour in the figures."""
    return PATH_COLORS.get(ALIASES.get(controller, controller), EE_COLOR)


def _hex(color: int) -> str:
    return f"#{color:06x}"


def _legend(arm: Arm, result: SimulationResult, ghost: bool, paths: bool, ee_color: int) -> str:
    name = html.escape(result.controller or "run")
    lines = [f"<b>{html.escape(arm.name)}</b> &middot; {name} &middot; {result.duration:.3g} s"]
    if paths:
        lines.append(
            f'<i style="background:{_hex(ee_color)}"></i>end-effector path '
            f"({html.escape(arm.tool_frame)})"
        )
        lines.append(f'<i style="background:{_hex(REFERENCE_COLOR)}"></i>reference path')
    if ghost:
        lines.append(
            f'<i style="background:{_hex(GHOST_COLOR)};opacity:{GHOST_OPACITY + 0.2}">'
            "</i>translucent: reference configuration"
        )
    lines.append("Open Controls &rsaquo; Animations to play, pause and scrub.")
    return "<br>".join(lines)


def _check_result(result: SimulationResult, arm: Arm) -> None:
    q = np.asarray(result.q)
    if q.ndim != 2 or q.shape[1] != arm.nq:
        raise ConfigError(
            "result",
            f"q of shape {q.shape}",
            f"does not fit {arm.name} (nq = {arm.nq}): load the arm the run used "
            "(same robot, same locked joints)",
        )
    if np.asarray(result.q_ref).shape != q.shape:
        raise ConfigError(
            "result",
            f"q_ref of shape {np.asarray(result.q_ref).shape}",
            f"must have the shape of q {q.shape}",
        )


def build_page(
    result: SimulationResult, arm: Arm, fps: float = 30.0, ghost: bool = True, paths: bool = True
) -> str:
    """The playback page of ``result`` on ``arm``, as HTML text (see :func:`write_html`)."""
    _check_result(result, arm)
    times, idx = frame_indices(result, fps)
    visuals = robot_visuals(arm)
    joints = joint_nodes(arm, visuals)
    q = np.asarray(result.q, dtype=float)
    q_ref = np.asarray(result.q_ref, dtype=float)

    objects = arm_commands(arm, visuals, ROBOT)
    scene = style_commands()
    pairs = []
    if ghost:
        scene += arm_commands(arm, visuals, GHOST, ghost=True, objects=False)
        pairs = [[visual_path(arm, ROBOT, v), visual_path(arm, GHOST, v)] for v in visuals]
    if not any(j != 0 for j in joints):
        raise ModelError(f"{arm.name}: no visual moves with a joint; nothing to animate")
    ee_color = path_color(result.controller)
    if paths:
        keep = path_indices(len(q))
        ee, ref = tool_positions(arm, q[keep]), tool_positions(arm, q_ref[keep])
        scene.append(
            set_object(
                f"{PATHS}/end_effector", line_object(stable_uuid("path", "ee"), ee, ee_color)
            )
        )
        scene.append(
            set_object(
                f"{PATHS}/reference", line_object(stable_uuid("path", "ref"), ref, REFERENCE_COLOR)
            )
        )
    target, distance = camera_fit(arm_points(arm, np.concatenate([q[idx], q_ref[idx]])))
    scene += camera_commands(target, distance)
    roots = {ROBOT: q[idx]}
    if ghost:
        roots[GHOST] = q_ref[idx]
    animation = animation_command(arm, joints, roots, fps)

    meta = {
        "format": 1,
        "robot": arm.name,
        "controller": result.controller,
        "fps": float(fps),
        "dt": float(result.dt),
        "duration": float(result.duration),
        "frames": len(times),
        "times": [float(x) for x in times],
        "sample_index": [int(i) for i in idx],
        "tool_frame": arm.tool_frame,
        "roots": {
            "robot": ROBOT,
            "ghost": GHOST if ghost else None,
            "paths": PATHS if paths else None,
        },
        "joints": {joint_path(arm, ROBOT, j): arm.model.names[j] for j in joints},
        "visuals": {visual_path(arm, ROBOT, v): v.name for v in visuals},
        "ghost": {"color": GHOST_COLOR, "opacity": GHOST_OPACITY, "pairs": pairs},
        "camera": {"target": [float(x) for x in target], "distance": distance},
    }
    blobs = {"objects": pack(objects), "scene": pack(scene), "animation": pack([animation])[0]}
    title = f"{arm.name}: {result.controller or 'run'} ({result.duration:.3g} s)"
    return _PAGE.format(
        title=html.escape(title),
        legend=_legend(arm, result, ghost, paths, ee_color),
        bundle=meshcat_bundle(),
        meta=_script_json(meta),
        commands=_script_json(blobs),
    )


def write_html(
    result: SimulationResult,
    arm: Arm,
    path: str | Path,
    fps: float = 30.0,
    ghost: bool = True,
    paths: bool = True,
) -> Path:
    """Write one self-contained HTML file that plays ``result`` as a Meshcat animation.

    Frames are the run's samples nearest k / fps, played at the recorded time scale;
    ``ghost`` adds the translucent arm at q_ref, ``paths`` the tool frame's path and its
    reference path. The page opens offline: the meshes and Meshcat's viewer are inside.
    """
    text = build_page(result, arm, fps=fps, ghost=ghost, paths=paths)
    return write_atomic(path, lambda f: f.write(text.encode("utf-8")))


def run_paths(target: str | Path, names: list[str]) -> dict[str, Path]:
    """Where the playbacks of several runs go: DIR/<run>.html for a folder (an existing one,
    or a name without suffix); for FILE, FILE itself for one run and FILE with ``_<run>``
    before its suffix for several."""
    target = Path(target)
    if target.is_dir() or not target.suffix:
        return {n: target / f"{n}.html" for n in names}
    if len(names) == 1:
        return {names[0]: target}
    return {n: target.with_name(f"{target.stem}_{n}{target.suffix}") for n in names}


def write_html_runs(
    results: dict[str, SimulationResult], arm: Arm, target: str | Path, fps: float = 30.0, **kwargs
) -> dict[str, Path]:
    """One playback file per run, placed by :func:`run_paths` (the scenarios' ``--html DIR``)."""
    paths = run_paths(target, list(results))
    return {n: write_html(results[n], arm, paths[n], fps=fps, **kwargs) for n in results}
