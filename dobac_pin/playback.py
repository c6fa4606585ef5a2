"""Static browser playback: a saved run as one self-contained Meshcat HTML file.

The page is Meshcat's own viewer (its JavaScript bundle inlined) fed with the commands a
Meshcat server would send it: the arm's visuals (URDF primitives, or the mesh files
themselves, embedded), a translucent ghost at the reference configuration, the
end-effector and reference paths as lines, a camera placed from the arm's size, and one
``set_animation`` whose tracks are the links' placements from Pinocchio's forward
kinematics, decimated to ``fps``. No server is started and the page fetches nothing: the
commands are msgpack blobs, base64-encoded in the page and decoded in place.

The scene layout (shared with :mod:`dobac_pin.live`)::

    /meshcat/robot/<joint>            placement oMi of each joint carrying visuals
    /meshcat/robot/<joint>/<geometry> fixed placement joint -> geometry (mesh scale included)
    /meshcat/ghost/...                the same, at the reference configuration
    /meshcat/paths/end_effector       line through the tool frame's positions
    /meshcat/paths/reference          line through the tool frame's reference positions
"""

from __future__ import annotations

import base64
import html
import json
import math
import uuid
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin
import umsgpack

from .arm import Arm
from .exceptions import ConfigError, ModelError
from .io import write_atomic
from .result import SimulationResult

ROBOT = "/meshcat/robot"
GHOST = "/meshcat/ghost"
PATHS = "/meshcat/paths"
GHOST_COLOR = 0x2CA02C  # the reference: green, translucent
GHOST_OPACITY = 0.3
REFERENCE_COLOR = 0x2CA02C
PATH_COLORS = {"controller1": 0x1F77B4, "controller2": 0xD62728, "pd": 0x7F7F7F, "oracle": 0x2CA02C}
EE_COLOR = 0xD62728  # a run whose controller has no colour of its own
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


def _uid(*parts: str) -> str:
    return str(uuid.uuid5(_UUID_NS, "/".join(parts)))


def _color_int(rgba) -> int:
    r, g, b = (int(round(255 * min(max(float(c), 0.0), 1.0))) for c in rgba[:3])
    return (r << 16) | (g << 8) | b


def _node_name(name: str) -> str:
    return name.replace("/", "_") or "_"


def _column_major(matrix: np.ndarray) -> list[float]:
    """A 4x4 matrix as three.js ``Matrix4.fromArray`` reads it."""
    return [float(x) for x in np.asarray(matrix, dtype=float).T.flatten()]


_Y_TO_Z = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])  # three.js y-axis -> z


def _primitive(geom, key: str) -> tuple[dict, np.ndarray] | None:
    """three.js JSON of a coal primitive and its intrinsic transform (axis along z)."""
    import coal

    eye = np.eye(4)
    if isinstance(geom, coal.Box):
        w, h, d = (2.0 * float(x) for x in geom.halfSide)
        return {"uuid": key, "type": "BoxGeometry", "width": w, "height": h, "depth": d}, eye
    if isinstance(geom, coal.Sphere):
        return {"uuid": key, "type": "SphereGeometry", "radius": float(geom.radius),
                "widthSegments": 32, "heightSegments": 16}, eye  # fmt: skip
    if isinstance(geom, coal.Ellipsoid):
        sphere = {"uuid": key, "type": "SphereGeometry", "radius": 1.0,
                  "widthSegments": 32, "heightSegments": 16}  # fmt: skip
        return sphere, np.diag([*map(float, geom.radii), 1.0])
    if isinstance(geom, coal.Cylinder):
        r, h = float(geom.radius), 2.0 * float(geom.halfLength)
        return {"uuid": key, "type": "CylinderGeometry", "radiusTop": r, "radiusBottom": r,
                "height": h, "radialSegments": 48}, _Y_TO_Z  # fmt: skip
    if isinstance(geom, coal.Cone):
        r, h = float(geom.radius), 2.0 * float(geom.halfLength)
        return {"uuid": key, "type": "CylinderGeometry", "radiusTop": 0.0, "radiusBottom": r,
                "height": h, "radialSegments": 48}, _Y_TO_Z  # fmt: skip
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
        "uuid": key, "type": "BufferGeometry",
        "data": {
            "attributes": {"position": {"itemSize": 3, "type": "Float32Array", "normalized": False,
                                        "array": umsgpack.Ext(0x17, v.tobytes())}},
            "index": {"itemSize": 1, "type": "Uint32Array", "normalized": False,
                      "array": umsgpack.Ext(0x16, f.tobytes())},
        },
    }  # fmt: skip


_MIME = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".gif": "image/gif",
         ".bmp": "image/bmp", ".tga": "image/x-tga", ".tif": "image/tiff", ".tiff": "image/tiff"}  # fmt: skip


def _dae_textures(path: Path) -> dict[str, str]:
    """The images a Collada file refers to, as data URIs keyed by the name it uses."""
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ModelError(f"{path} is not a readable Collada file: {exc}") from exc
    out = {}
    for el in root.iter():
        if el.tag.endswith("init_from") and el.text and Path(el.text.strip()).suffix.lower() in _MIME:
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
        native = {"uuid": key + "-object", "type": "_meshfile_object", "format": "dae",
                  "data": data, "resources": _dae_textures(path)}  # fmt: skip
    return geometry, native


def _stick_figure(arm: Arm) -> list[Visual]:
    """Spheres at the joints and cylinders between them: an arm with no visuals loaded."""
    model = arm.model
    data = model.createData()
    pin.forwardKinematics(model, data, arm.q_home)
    reach = sum(float(np.linalg.norm(model.jointPlacements[j].translation)) for j in range(1, model.njoints))
    radius = max(0.02 * reach, 0.01)
    visuals = []
    for j in range(1, model.njoints):
        name = _node_name(model.names[j])
        sphere = {"uuid": _uid("stick", name, "joint"), "type": "SphereGeometry",
                  "radius": 1.6 * radius, "widthSegments": 24, "heightSegments": 12}  # fmt: skip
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
            rod = {"uuid": _uid("stick", name, "rod"), "type": "CylinderGeometry",
                   "radiusTop": radius, "radiusBottom": radius, "height": length,
                   "radialSegments": 24}  # fmt: skip
            visuals.append(Visual(f"{name}_link", int(model.parents[j]), T @ _Y_TO_Z, rod, 0x4477CC))
    fid = arm.frame_id(arm.tool_frame)
    frame = model.frames[fid]
    tip = {"uuid": _uid("stick", "tool"), "type": "SphereGeometry", "radius": 1.3 * radius,
           "widthSegments": 24, "heightSegments": 12}  # fmt: skip
    visuals.append(Visual("tool", int(frame.parentJoint), frame.placement.homogeneous, tip, 0xE07020))
    return visuals


def robot_visuals(arm: Arm) -> list[Visual]:
    """The arm's visuals as three.js objects: primitives, embedded mesh files, or (with no
    visual model, or none of its geometries drawable) a stick figure of the kinematic tree."""
    visuals: list[Visual] = []
    gmodel = arm.visual_model
    skipped = []
    for obj in getattr(gmodel, "geometryObjects", []):
        key = _uid(arm.name, obj.name)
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
        visuals.append(Visual(
            _node_name(obj.name), int(obj.parentJoint), obj.placement.homogeneous @ intrinsic,
            geometry, _color_int(rgba), float(rgba[3]), native, source,
        ))  # fmt: skip
    if skipped:
        warnings.warn(f"{arm.name}: cannot draw the visuals {', '.join(skipped)}", stacklevel=2)
    return visuals or _stick_figure(arm)


def _phong(key: str, color: int, opacity: float = 1.0, ghost: bool = False) -> dict:
    transparent = ghost or opacity < 1.0
    material = {"uuid": key, "type": "MeshPhongMaterial", "color": color, "side": 2,
                "transparent": transparent, "opacity": opacity, "shininess": 30}  # fmt: skip
    if ghost:
        material["depthWrite"] = False
    return material


def object_json(visual: Visual, root: str, ghost: bool = False) -> dict:
    """The three.js object JSON of ``set_object`` for one visual.

    A Collada file keeps its own materials (``_meshfile_object``) unless it is drawn as the
    ghost; everything else is a Mesh of the geometry with a Phong material.
    """
    key = _uid(root, visual.name, visual.geometry["uuid"])
    if visual.native is not None and not ghost:
        return {"metadata": {"version": 4.5, "type": "Object"}, "geometries": [], "materials": [],
                "object": {**visual.native, "uuid": key}}  # fmt: skip
    geometry = {**visual.geometry, "uuid": key + "-g"}
    material = (_phong(key + "-m", GHOST_COLOR, GHOST_OPACITY, ghost=True) if ghost
                else _phong(key + "-m", visual.color, visual.opacity))  # fmt: skip
    return {
        "metadata": {"version": 4.5, "type": "Object"},
        "geometries": [geometry], "materials": [material],
        "object": {"uuid": key, "type": "Mesh", "geometry": geometry["uuid"],
                   "material": material["uuid"], "matrix": _column_major(np.eye(4))},
    }  # fmt: skip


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


def arm_commands(arm: Arm, visuals: list[Visual], root: str, ghost: bool = False,
                 objects: bool = True) -> list[dict]:  # fmt: skip
    """``set_object`` of every visual (unless ``objects`` is False) and its fixed placement."""
    cmds = []
    for v in visuals:
        path = visual_path(arm, root, v)
        if objects:
            cmds.append(set_object(path, object_json(v, root, ghost)))
        cmds.append(set_transform(path, v.placement))
    return cmds


def joint_placements(arm: Arm, q: np.ndarray, joints: list[int]) -> list[np.ndarray]:
    """oMi (4x4) of each of ``joints`` at configuration q (forward kinematics)."""
    pin.forwardKinematics(arm.model, arm.data, q)
    return [arm.data.oMi[j].homogeneous for j in joints]


def tool_positions(arm: Arm, qs: np.ndarray) -> np.ndarray:
    """(n, 3) world positions of the tool frame along configurations qs."""
    fid = arm.frame_id(arm.tool_frame)
    out = np.empty((len(qs), 3))
    for k, q in enumerate(qs):
        pin.framesForwardKinematics(arm.model, arm.data, q)
        out[k] = arm.data.oMf[fid].translation
    return out


def line_object(key: str, points: np.ndarray, color: int, linewidth: float = 2.0) -> dict:
    """three.js JSON of a polyline through ``points`` (n, 3)."""
    pts = np.ascontiguousarray(points, dtype=np.float32)
    geometry = {"uuid": key + "-g", "type": "BufferGeometry", "data": {"attributes": {
        "position": {"itemSize": 3, "type": "Float32Array", "normalized": False,
                     "array": umsgpack.Ext(0x17, pts.tobytes())}}}}  # fmt: skip
    material = {"uuid": key + "-m", "type": "LineBasicMaterial", "color": color,
                "linewidth": linewidth, "transparent": False, "opacity": 1.0}  # fmt: skip
    return {
        "metadata": {"version": 4.5, "type": "Object"},
        "geometries": [geometry], "materials": [material],
        "object": {"uuid": key, "type": "Line", "geometry": geometry["uuid"],
                   "material": material["uuid"], "matrix": _column_major(np.eye(4))},
    }  # fmt: skip


def scene_extent(arm: Arm, qs: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre and radius [m] of a sphere holding the arm over the configurations qs."""
    model, data = arm.model, arm.data
    pts = [np.zeros(3)]
    step = max(1, len(qs) // 60)
    for q in qs[::step]:
        pin.framesForwardKinematics(model, data, q)
        pts += [data.oMi[j].translation.copy() for j in range(model.njoints)]
        pts += [f.translation.copy() for f in data.oMf]
    pts = np.array(pts)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = 0.5 * (lo + hi)
    radius = 0.5 * float(np.linalg.norm(hi - lo))
    return centre, max(radius, 0.15) + 0.1 * max(radius, 0.15)


def camera_commands(centre: np.ndarray, radius: float, direction=(1.0, -1.4, 0.9)) -> list[dict]:
    """Aim Meshcat's default camera at ``centre`` from far enough to hold the sphere."""
    d = np.asarray(direction, dtype=float)
    d /= np.linalg.norm(d)
    distance = 1.25 * radius / math.tan(math.radians(FOV) / 2)
    offset = distance * d
    target = np.eye(4)
    target[:3, 3] = centre
    # The camera sits in /Cameras/default/rotated, whose axes are three.js's (y up):
    # a world offset (x, y, z) is (x, z, -y) there; the orbit target is the node's origin.
    return [
        set_transform("/Cameras/default", target),
        set_property("/Cameras/default/rotated/<object>", "position",
                     [float(offset[0]), float(offset[2]), float(-offset[1])]),
    ]  # fmt: skip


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


def animation_command(arm: Arm, joints: list[int], roots_qs: dict[str, np.ndarray], fps: float,
                      play: bool = True) -> dict:  # fmt: skip
    """One ``set_animation``: for each root, the moving joints' placements along its qs."""
    animations = []
    for root, qs in roots_qs.items():
        per_frame = [joint_placements(arm, q, joints) for q in qs]
        for i, j in enumerate(joints):
            if j == 0:
                continue  # the fixed base does not move
            clip = {"fps": float(fps), "name": "default",
                    "tracks": _tracks([frame[i] for frame in per_frame])}  # fmt: skip
            animations.append({"path": joint_path(arm, root, j), "clip": clip})
    return {"type": "set_animation", "path": "", "animations": animations,
            "options": {"play": play, "repetitions": 1}}  # fmt: skip


def _decimate_path(points: np.ndarray, limit: int = MAX_PATH_POINTS) -> np.ndarray:
    if len(points) <= limit:
        return points
    idx = np.unique(np.linspace(0, len(points) - 1, limit).round().astype(int))
    return points[idx]


# --------------------------------------------------------------------------- the page


def meshcat_bundle() -> str:
    """Meshcat's viewer bundle (main.min.js), the one its own ``static_html`` inlines."""
    path = Path(str(resources.files("meshcat") / "viewer" / "dist" / "main.min.js"))
    text = path.read_text(encoding="utf-8")
    if "</script" in text.lower():  # cannot happen with meshcat 0.3.2; guards the inlining
        raise ModelError(f"{path} cannot be inlined in a <script> element")
    return text


def pack(commands: list[dict]) -> list[str]:
    """Each command as meshcat's server sends it (msgpack), base64-encoded for the page."""
    return [base64.b64encode(umsgpack.packb(c)).decode("ascii") for c in commands]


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
  function run(b64) {{
    var text = atob(b64), bytes = new Uint8Array(text.length);
    for (var i = 0; i < text.length; i++) bytes[i] = text.charCodeAt(i);
    viewer.handle_command_bytearray(bytes);
  }}
  // The ghost shares the robot's geometries (no second copy of the meshes in the file).
  function ghost(pairs) {{
    pairs.forEach(function (pair) {{
      var src = viewer.scene_tree.find(split(pair[0]).concat(["<object>"])).object;
      var copy = src.clone();
      copy.material = new THREE.MeshPhongMaterial({{color: meta.ghost.color,
        transparent: true, opacity: meta.ghost.opacity, depthWrite: false, side: THREE.DoubleSide}});
      copy.castShadow = false;
      viewer.scene_tree.find(split(pair[1]).concat(["<object>"])).set_object(copy);
    }});
  }}
  try {{
    blobs.objects.forEach(run);
    ghost(meta.ghost.pairs);
    blobs.scene.forEach(run);
    run(blobs.animation);
    viewer.set_dirty();
    window.dobacReady = true;
  }} catch (err) {{
    var box = document.createElement("div");
    box.id = "dobac-error";
    box.textContent = "playback failed to load: " + err;
    document.body.appendChild(box);
    console.error(err);
  }}
}})();
</script>
</body>
</html>
"""


def _hex(color: int) -> str:
    return f"#{color:06x}"


def _legend(arm: Arm, result: SimulationResult, ghost: bool, paths: bool, ee_color: int) -> str:
    name = html.escape(result.controller or "run")
    lines = [f"<b>{html.escape(arm.name)}</b> &middot; {name} &middot; "
             f"{result.duration:.3g} s"]  # fmt: skip
    if paths:
        lines.append(f'<i style="background:{_hex(ee_color)}"></i>end-effector path '
                     f"({html.escape(arm.tool_frame)})")  # fmt: skip
        lines.append(f'<i style="background:{_hex(REFERENCE_COLOR)}"></i>reference path')
    if ghost:
        lines.append(f'<i style="background:{_hex(GHOST_COLOR)};opacity:{GHOST_OPACITY + 0.2}">'
                     "</i>translucent: reference configuration")  # fmt: skip
    lines.append("Open Controls &rsaquo; Animations to play, pause and scrub.")
    return "<br>".join(lines)


def _check_result(result: SimulationResult, arm: Arm) -> None:
    q = np.asarray(result.q)
    if q.ndim != 2 or q.shape[1] != arm.nq:
        raise ConfigError("result", f"q of shape {q.shape}",
                          f"does not fit {arm.name} (nq = {arm.nq}): load the arm the run used "
                          "(same robot, same locked joints)")  # fmt: skip
    if np.asarray(result.q_ref).shape != q.shape:
        raise ConfigError("result", f"q_ref of shape {np.asarray(result.q_ref).shape}",
                          f"must have the shape of q {q.shape}")  # fmt: skip


def build_page(result: SimulationResult, arm: Arm, fps: float = 30.0, ghost: bool = True,
               paths: bool = True) -> str:  # fmt: skip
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
    ee_color = PATH_COLORS.get(result.controller, EE_COLOR)
    if paths:
        ee = _decimate_path(tool_positions(arm, q))
        ref = _decimate_path(tool_positions(arm, q_ref))
        scene.append(set_object(f"{PATHS}/end_effector", line_object(_uid("path", "ee"), ee, ee_color)))
        scene.append(set_object(f"{PATHS}/reference",
                                line_object(_uid("path", "ref"), ref, REFERENCE_COLOR)))  # fmt: skip
    centre, radius = scene_extent(arm, np.concatenate([q[idx], q_ref[idx]]))
    scene += camera_commands(centre, radius)
    roots = {ROBOT: q[idx]}
    if ghost:
        roots[GHOST] = q_ref[idx]
    animation = animation_command(arm, joints, roots, fps)

    meta = {
        "format": 1, "robot": arm.name, "controller": result.controller, "fps": float(fps),
        "dt": float(result.dt), "duration": float(result.duration), "frames": len(times),
        "times": [float(x) for x in times], "sample_index": [int(i) for i in idx],
        "tool_frame": arm.tool_frame, "roots": {"robot": ROBOT, "ghost": GHOST if ghost else None,
                                               "paths": PATHS if paths else None},
        "joints": {joint_path(arm, ROBOT, j): arm.model.names[j] for j in joints},
        "visuals": {visual_path(arm, ROBOT, v): v.name for v in visuals},
        "ghost": {"color": GHOST_COLOR, "opacity": GHOST_OPACITY, "pairs": pairs},
        "camera": {"target": [float(x) for x in centre], "radius": radius},
    }  # fmt: skip
    blobs = {"objects": pack(objects), "scene": pack(scene), "animation": pack([animation])[0]}
    title = f"{arm.name}: {result.controller or 'run'} ({result.duration:.3g} s)"
    return _PAGE.format(
        title=html.escape(title), legend=_legend(arm, result, ghost, paths, ee_color),
        bundle=meshcat_bundle(), meta=_script_json(meta), commands=_script_json(blobs),
    )  # fmt: skip


def write_html(result: SimulationResult, arm: Arm, path: str | Path, fps: float = 30.0,
               ghost: bool = True, paths: bool = True) -> Path:  # fmt: skip
    """Write one self-contained HTML file that plays ``result`` as a Meshcat animation.

    Frames are the run's samples nearest k / fps, played at the recorded time scale;
    ``ghost`` adds the translucent arm at q_ref, ``paths`` the tool frame's path and its
    reference path. The page opens offline: the meshes and Meshcat's viewer are inside.
    """
    text = build_page(result, arm, fps=fps, ghost=ghost, paths=paths)
    return write_atomic(path, lambda f: f.write(text.encode("utf-8")))


def write_html_runs(results: dict[str, SimulationResult], arm: Arm, target: str | Path,
                    fps: float = 30.0, **kwargs) -> dict[str, Path]:  # fmt: skip
    """One playback file per run: ``target`` is a folder (``DIR/<run>.html``) or, for a
    name ending in .html, the file name with ``_<run>`` inserted when there are several."""
    target = Path(target)
    out = {}
    for name, result in results.items():
        if target.suffix.lower() in (".html", ".htm"):
            path = target if len(results) == 1 else target.with_name(f"{target.stem}_{name}{target.suffix}")
        else:
            path = target / f"{name}.html"
        out[name] = write_html(result, arm, path, fps=fps, **kwargs)
    return out
