"""Static playback (dobac_pin.viz.playback and its scene, camera, animation and page
modules), the report page (dobac_pin.viz.report) and the ``play`` command
(dobac_pin.cli.play), checked in a real headless Chromium.

The browser tests read the three.js scene of the page (``viewer.scene_tree``) with
``page.evaluate`` and compare it with Pinocchio's forward kinematics and geometry
placements; they skip only when Debian's /usr/bin/chromium is missing (CI installs it).
"""

from __future__ import annotations

import argparse
import base64
import gzip
import io
import json
import math
import re
import struct
import threading
import uuid
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import psutil
import pytest
import umsgpack
from browser import (  # noqa: I001
    LoadedPage,
    chromium,  # noqa: F401 - a fixture
    geometry_placements,
    synthetic_result,
    world_matrices,
)
from PIL import Image

import dobac_pin as dp
from dobac_pin import cli
from dobac_pin.cli import Parser
from dobac_pin.cli.play import add_play_parser, add_playback_options, after_simulate, arm_meta
from dobac_pin.exceptions import ConfigError, DobacError
from dobac_pin.model import load_arm
from dobac_pin.viz import animation, page, playback, plots, scene
from dobac_pin.viz.report import write_report

FK_TOL = 1e-4  # [m] and [-] (rotation matrix entries)


# --------------------------------------------------------------------------- arms and runs


def write_stl(path: Path) -> Path:
    """A binary STL tetrahedron, 0.1 m along each axis."""
    v = np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]], dtype=np.float32)
    faces = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
    data = bytearray(b"dobac_pin test tetrahedron".ljust(80, b" ") + struct.pack("<I", len(faces)))
    for f in faces:
        a, b, c = v[list(f)]
        normal = np.cross(b - a, c - a)
        data += struct.pack("<12fH", *(normal / np.linalg.norm(normal)), *a, *b, *c, 0)
    path.write_bytes(bytes(data))
    return path


STL_URDF = """<?xml version="1.0"?>
<robot name="stl_arm">
  <link name="base">
    <visual><geometry><box size="0.2 0.2 0.05"/></geometry></visual>
  </link>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="{l1}"/><origin xyz="0 0 0.05"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="50" velocity="5"/>
  </joint>
  <link name="{l1}">
    <inertial>
      <origin xyz="0.2 0 0"/><mass value="1"/>
      <inertia ixx="0.01" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.2 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.03" length="0.4"/></geometry>
    </visual>
  </link>
  <joint name="j2" type="revolute">
    <parent link="{l1}"/><child link="l2"/><origin xyz="0.4 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="50" velocity="5"/>
  </joint>
  <link name="l2">
    <inertial>
      <origin xyz="0.1 0 0"/><mass value="0.5"/>
      <inertia ixx="0.005" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual><geometry><mesh filename="{stl}" scale="2 1.5 1"/></geometry></visual>
    <visual><origin xyz="0.25 0 0"/><geometry><sphere radius="0.04"/></geometry></visual>
    <visual>
      <origin xyz="0.1 0.05 0.05" rpy="0.4 -0.3 0.7"/>
      <geometry><mesh filename="{stl}" scale="1 -2 1.5"/></geometry>
    </visual>
    <visual>
      <origin xyz="0.15 -0.05 0" rpy="0.2 0.5 -0.4"/>
      <geometry><box size="0.06 0.03 0.02"/></geometry>
    </visual>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="l2"/><child link="{tool}"/><origin xyz="0.3 0 0"/>
  </joint>
  <link name="{tool}"/>
</robot>
"""  # a scaled and a mirrored mesh, and every primitive a URDF can hold


def stl_urdf(folder: Path, l1: str = "l1", tool: str = "tool") -> Path:
    stl = write_stl(folder / "tetra.stl")
    urdf = folder / "stl_arm.urdf"
    urdf.write_text(STL_URDF.format(stl=stl, l1=l1, tool=tool))
    return urdf


@pytest.fixture(scope="module")
def stl_arm(tmp_path_factory) -> dp.Arm:
    return load_arm(stl_urdf(tmp_path_factory.mktemp("stl_arm")))


@pytest.fixture(scope="module")
def shapes_arm(stl_arm) -> dp.Arm:
    """The STL arm with the coal primitives a URDF cannot hold added to its visuals."""
    gmodel = stl_arm.visual_model.copy()
    for name, joint, xyz, rpy, shape in [
        ("capsule", 1, (0.1, 0.08, 0.0), (0.3, 0.2, 0.1), coal.Capsule(0.02, 0.1)),
        ("ellipsoid", 2, (0.2, 0.0, 0.08), (0.0, 0.4, 0.9), coal.Ellipsoid(0.05, 0.03, 0.02)),
        ("cone", 2, (0.05, -0.08, 0.0), (1.0, 0.0, 0.3), coal.Cone(0.03, 0.12)),
    ]:
        placement = pin.SE3(pin.rpy.rpyToMatrix(*rpy), np.array(xyz))
        gmodel.addGeometryObject(pin.GeometryObject(name, joint, placement, shape))
    return dp.Arm(stl_arm.model, name="shapes", tool_frame=stl_arm.tool_frame, visual_model=gmodel)


@pytest.fixture(scope="module")
def closed_loop_run():
    """Controller 1 on the paper's simulation for 2 s: (arm, result)."""
    study = dp.paper_simulation()
    arm = study.load_arm()
    plant = dp.Plant(arm, study.plant)
    ctl = dp.make_controller("controller1", arm, study.law, study.reference, 2.0, gains=study.gains)
    return arm, dp.simulate(plant, ctl, study.reference, 2.0)


def raw_blobs(text: str) -> dict:
    """The page's packed commands: {"objects": [b64...], "scene": [...], "runs": [{"scene":
    [...], "animation": b64}]}."""
    return json.loads(text.split('id="dobac-commands" type="application/json">')[1].split("<")[0])


def decode(b64: str) -> dict:
    return umsgpack.unpackb(gzip.decompress(base64.b64decode(b64)))


def page_blobs(text: str, run: int = 0) -> dict:
    """The commands a page runs to show ``run``, decoded: {"objects": [...], "scene": [...]
    (the page's, then the run's), "animation": {...}}."""
    blobs = raw_blobs(text)
    return {
        "objects": [decode(b) for b in blobs["objects"]],
        "scene": [decode(b) for b in blobs["scene"] + blobs["runs"][run]["scene"]],
        "animation": decode(blobs["runs"][run]["animation"]),
    }


def page_meta(text: str) -> dict:
    return json.loads(text.split('id="dobac-playback" type="application/json">')[1].split("<")[0])


# --------------------------------------------------------------------------- browser


JS_SEEK = "(t) => { viewer.animator.pause(); viewer.animator.seek(t); viewer.set_dirty(); }"
JS_CAPTURE = "() => viewer.capture_image()"
JS_ROBOT_VISIBLE = """(v) => { viewer.scene_tree.find(["meshcat", "robot"]).object.visible = v;
  viewer.set_dirty(); }"""
JS_FIND = "const find = (p) => viewer.scene_tree.find(p.split('/').filter((x) => x)).object;"


def capture(loaded: LoadedPage) -> np.ndarray:
    uri = loaded.evaluate(JS_CAPTURE)
    img = Image.open(io.BytesIO(base64.b64decode(uri.split(",", 1)[1]))).convert("RGBA")
    return np.asarray(img, dtype=np.int16)


def changed_share(a: np.ndarray, b: np.ndarray, threshold: int = 10) -> float:
    """Share of pixels where some channel differs by more than ``threshold`` (of 255)."""
    return float(np.mean(np.abs(a - b).max(axis=2) > threshold))


def ghost_path(path: str) -> str:
    return path.replace("/meshcat/robot/", "/meshcat/ghost/", 1)


ROBOTS = ["two_link_planar", "ur5", "stl_arm", "shapes"]


@pytest.fixture(scope="module", params=ROBOTS)
def played(request, chromium, tmp_path_factory):  # noqa: F811 - the fixture
    """(loaded page, arm, result, meta) of a playback file of each robot."""
    name = request.param
    if name == "two_link_planar":
        arm, result = request.getfixturevalue("closed_loop_run")  # a real closed-loop run
    else:
        fixture = {"stl_arm": "stl_arm", "shapes": "shapes_arm"}.get(name)
        arm = request.getfixturevalue(fixture) if fixture else load_arm(name)
        result = synthetic_result(arm)
    path = playback.write_html(
        result, arm, tmp_path_factory.mktemp("html") / f"{name}.html", fps=20
    )
    loaded = LoadedPage(chromium, path.resolve().as_uri())
    meta = json.loads(loaded.evaluate("document.getElementById('dobac-playback').textContent"))
    yield loaded, arm, result, meta
    loaded.close()


def test_page_fetches_nothing_and_logs_no_error(played):
    loaded, _, _, _ = played
    outside = [u for u in loaded.requests if not u.startswith(("file:", "data:"))]
    assert outside == []
    assert loaded.errors == []
    assert loaded.evaluate("document.getElementById('dobac-error')") is None


def test_robot_is_drawn(played):
    loaded, _, _, meta = played
    loaded.evaluate(JS_SEEK, meta["times"][len(meta["times"]) // 2])
    shown = capture(loaded)
    loaded.evaluate(JS_ROBOT_VISIBLE, False)
    hidden = capture(loaded)
    loaded.evaluate(JS_ROBOT_VISIBLE, True)
    assert changed_share(shown, capture(loaded)) == 0.0  # the capture is deterministic
    share = changed_share(shown, hidden)
    print(f"robot drawn: {share:.2%} of the pixels change when it is hidden")
    assert share > 0.005  # the arm covers a measurable share


@pytest.mark.parametrize("where", [0.0, 0.37, 1.0])
def test_seeking_puts_each_geometry_at_its_placement(played, where):
    """Each geometry's node, robot and ghost, is at Pinocchio's oMg . diag(meshScale)."""
    loaded, arm, result, meta = played
    k = int(round(where * (meta["frames"] - 1)))
    t, i = meta["times"][k], meta["sample_index"][k]
    assert abs(result.t[i] - t) <= result.dt / 2 + 1e-12  # the nearest sample
    loaded.evaluate(JS_SEEK, t)
    gmodel = scene.ArmScene(arm).geometry_model
    for q, root in ((result.q[i], "robot"), (result.q_ref[i], "ghost")):
        expected = geometry_placements(arm.model, gmodel, q)
        paths = {p if root == "robot" else ghost_path(p): n for p, n in meta["visuals"].items()}
        got = world_matrices(loaded, list(paths))
        for (path, name), M in zip(paths.items(), got, strict=True):
            np.testing.assert_allclose(M, expected[name], atol=FK_TOL, err_msg=path)


def test_two_frames_give_different_images(played):
    loaded, _, _, meta = played
    loaded.evaluate(JS_SEEK, meta["times"][0])
    first = capture(loaded)
    loaded.evaluate(JS_SEEK, meta["times"][-1])
    last = capture(loaded)
    share = changed_share(first, last)
    print(f"first and last frames differ in {share:.2%} of the pixels")
    assert share > 0.001


def test_animation_runs_at_the_recorded_time_scale(played):
    loaded, _, result, meta = played
    duration = loaded.evaluate("viewer.animator.duration")
    assert duration == pytest.approx(meta["times"][-1], abs=1e-6)
    assert result.t[-1] - duration < 1.0 / meta["fps"]
    # Play, and at each animation update note the wall-clock time: the animation's own
    # clock must have advanced by as much (whatever the frame rate of the renderer).
    animated, wall = loaded.evaluate("""async () => {
      const a = viewer.animator, update = a.update;
      let stamp = null;
      a.update = function () { update.call(a); if (a.playing) stamp = performance.now(); };
      a.reset(); a.play();
      const start = performance.now();
      const result = await new Promise((resolve) => {
        const tick = () => {
          const t = a.actions[0].time;
          if ((t > 0.5 && stamp !== null) || performance.now() - start > 20000) {
            resolve([t, (stamp - start) / 1000]);
          } else requestAnimationFrame(tick);
        };
        requestAnimationFrame(tick);
      });
      a.update = update; a.pause();
      return result; }""")
    assert animated > 0.5
    assert animated == pytest.approx(wall, rel=0.02, abs=0.02)  # animation seconds = wall seconds


def test_paths_follow_the_tool_frame(played):
    loaded, arm, result, _ = played
    pts = loaded.evaluate("""() => ["end_effector", "reference"].map((n) => {
      const a = viewer.scene_tree.find(["meshcat", "paths", n, "<object>"]).object
        .geometry.attributes.position.array;
      return [Array.from(a.slice(0, 3)), Array.from(a.slice(a.length - 3)), a.length / 3]; })""")
    for (first, last, count), qs in zip(pts, (result.q, result.q_ref), strict=True):
        ends = scene.tool_positions(arm, qs[[0, -1]])
        np.testing.assert_allclose(first, ends[0], atol=1e-5)
        np.testing.assert_allclose(last, ends[1], atol=1e-5)
        assert count == min(len(qs), scene.MAX_PATH_POINTS)


def test_camera_holds_the_arm_in_view(played):
    """Every joint, at every frame, projects inside the viewport."""
    loaded, arm, result, meta = played
    idx = meta["sample_index"][:: max(1, meta["frames"] // 25)]
    points = []
    for q in result.q[idx]:
        pin.framesForwardKinematics(arm.model, arm.data, q)
        points += [arm.data.oMi[j].translation.tolist() for j in range(arm.model.njoints)]
        points.append(arm.data.oMf[arm.frame_id(arm.tool_frame)].translation.tolist())
    ndc = loaded.evaluate(
        """(pts) => {
      const THREE = MeshCat.THREE, cam = viewer.camera;
      viewer.render(); viewer.scene.updateMatrixWorld(true); cam.updateMatrixWorld(true);
      return pts.map((p) => new THREE.Vector3(p[0], p[1], p[2])
        .applyMatrix4(viewer.scene.matrixWorld).project(cam).toArray()); }""",
        points,
    )
    ndc = np.array(ndc)
    assert np.all(np.abs(ndc[:, :2]) < 0.95), ndc[np.abs(ndc[:, :2]).max(axis=1).argmax()]
    assert np.all(np.abs(ndc[:, :2]).max(axis=0) > 0.15)  # and not a speck in the middle


def test_mesh_scale_survives_the_animation(played):
    """The animation moves position and quaternion only: the scale each node got from its
    first set_transform is still there mid-run, for the robot and the ghost."""
    loaded, arm, _, meta = played
    loaded.evaluate(JS_SEEK, meta["times"][meta["frames"] // 2])
    gmodel = scene.ArmScene(arm).geometry_model
    for path, name in meta["visuals"].items():
        g = gmodel.geometryObjects[gmodel.getGeometryId(name)]
        for p in (path, ghost_path(path)):
            s = loaded.evaluate(f"(p) => {{ {JS_FIND} return find(p).scale.toArray(); }}", p)
            # three.js keeps a mirroring on the x axis: the sizes, and the handedness
            np.testing.assert_allclose(np.abs(s), np.abs(g.meshScale), rtol=1e-6, err_msg=p)
            assert np.prod(s) * np.prod(g.meshScale) > 0, p


def test_ghost_is_translucent_green_and_shares_the_meshes(played):
    loaded, _, _, meta = played
    found = loaded.evaluate(
        f"""(pairs) => {{ {JS_FIND}
      return pairs.map(([r, g]) => {{
        const meshes = (p) => {{ const out = []; find(p).traverse((o) => {{
          if (o.isMesh) out.push(o); }}); return out; }};
        const robot = meshes(r), ghost = meshes(g);
        return [robot.length, ghost.length,
          ghost.every((m, i) => m.geometry === robot[i].geometry),
          ghost.map((m) => [m.material.transparent, m.material.opacity,
                            m.material.color.getHex(), m.material.depthWrite])]; }}); }}""",
        meta["ghost"]["pairs"],
    )
    assert len(found) == len(meta["visuals"]) > 0
    for n_robot, n_ghost, shared, materials in found:
        assert n_robot == n_ghost > 0 and shared  # the same geometry objects: stored once
        for transparent, opacity, color, depth_write in materials:
            assert transparent and not depth_write
            assert opacity == pytest.approx(scene.GHOST_OPACITY)
            assert color == scene.GHOST_COLOR
    shown = capture(loaded)
    loaded.evaluate(
        "() => { viewer.scene_tree.find(['meshcat', 'ghost']).object.visible = false;"
        " viewer.set_dirty(); }"
    )
    hidden = capture(loaded)
    loaded.evaluate(
        "() => { viewer.scene_tree.find(['meshcat', 'ghost']).object.visible = true;"
        " viewer.set_dirty(); }"
    )
    assert changed_share(shown, hidden) > 0.002  # the ghost is drawn


JS_LOCAL_BOXES = """([paths, inverses]) => {
  const THREE = MeshCat.THREE, scene = viewer.scene;
  scene.updateMatrixWorld(true);
  const toWorld = scene.matrixWorld.clone().invert();
  return paths.map((p, i) => {
    const node = viewer.scene_tree.find(p.split("/").filter((x) => x)).object;
    const toLocal = new THREE.Matrix4().fromArray(inverses[i]).multiply(toWorld);
    const box = new THREE.Box3(), v = new THREE.Vector3();
    node.traverse((o) => {
      if (!o.isMesh) return;
      const m = toLocal.clone().multiply(o.matrixWorld), pos = o.geometry.attributes.position;
      for (let k = 0; k < pos.count; k++) {
        box.expandByPoint(v.fromBufferAttribute(pos, k).applyMatrix4(m));
      }
    });
    return [box.min.toArray(), box.max.toArray()];
  }); }"""


def model_box(g: pin.GeometryObject) -> tuple[np.ndarray, np.ndarray]:
    """The box a geometry fills in its own frame (oMg, unscaled), from coal's shape."""
    shape = g.geometry
    if isinstance(shape, coal.Box):
        h = np.asarray(shape.halfSide)
    elif isinstance(shape, coal.Sphere):
        h = np.full(3, shape.radius)
    elif isinstance(shape, coal.Ellipsoid):
        h = np.asarray(shape.radii)
    elif isinstance(shape, (coal.Cylinder, coal.Cone)):
        h = np.array([shape.radius, shape.radius, shape.halfLength])
    elif isinstance(shape, coal.Capsule):
        h = np.array([shape.radius, shape.radius, shape.halfLength + shape.radius])
    else:  # a mesh file: coal's vertices carry the mesh scale
        v = np.asarray(shape.vertices())
        return v.min(axis=0), v.max(axis=0)
    return -h, h


@pytest.mark.parametrize("root", ["robot", "ghost"])
def test_every_shape_is_drawn_at_its_size(chromium, shapes_arm, tmp_path, root):  # noqa: F811
    """Scaled and mirrored meshes, boxes, cylinders, spheres, capsules, ellipsoids and
    cones: the vertices the page draws, brought into each geometry's own frame (Pinocchio's
    oMg), fill the box the model says, mid-animation, for the robot and the ghost."""
    result = synthetic_result(shapes_arm, duration=1.0)
    path = playback.write_html(result, shapes_arm, tmp_path / "shapes.html", fps=20)
    loaded = LoadedPage(chromium, path.resolve().as_uri())
    try:
        meta = json.loads(loaded.evaluate("document.getElementById('dobac-playback').textContent"))
        k = meta["frames"] // 2
        loaded.evaluate(JS_SEEK, meta["times"][k])
        i = meta["sample_index"][k]
        q = result.q[i] if root == "robot" else result.q_ref[i]
        gmodel = shapes_arm.visual_model
        kinds = {type(g.geometry).__name__ for g in gmodel.geometryObjects}
        assert kinds >= {"Box", "Sphere", "Cylinder", "Capsule", "Ellipsoid", "Cone"}
        assert {tuple(g.meshScale) for g in gmodel.geometryObjects} >= {(2, 1.5, 1), (1, -2, 1.5)}
        data, gdata = shapes_arm.model.createData(), gmodel.createData()
        pin.forwardKinematics(shapes_arm.model, data, q)
        pin.updateGeometryPlacements(shapes_arm.model, data, gmodel, gdata)
        paths = {p if root == "robot" else ghost_path(p): n for p, n in meta["visuals"].items()}
        assert sorted(paths.values()) == sorted(g.name for g in gmodel.geometryObjects)
        inverses = [
            gdata.oMg[gmodel.getGeometryId(n)].inverse().homogeneous.T.flatten().tolist()
            for n in paths.values()
        ]
        boxes = loaded.evaluate(JS_LOCAL_BOXES, [list(paths), inverses])
        for (path_, name), (lo, hi) in zip(paths.items(), boxes, strict=True):
            want_lo, want_hi = model_box(gmodel.geometryObjects[gmodel.getGeometryId(name)])
            tol = 0.012 * float(np.max(want_hi - want_lo)) + 1e-6  # tessellation of round shapes
            np.testing.assert_allclose(lo, want_lo, atol=tol, err_msg=path_)
            np.testing.assert_allclose(hi, want_hi, atol=tol, err_msg=path_)
    finally:
        loaded.close()


MARKUP = "</script><script>window.pwned = 1;</script><!--&\u2028"


def test_markup_in_names_cannot_escape_the_page(chromium, tmp_path):  # noqa: F811
    """Names with ``</script>`` (the arm's, a link's, the tool frame's, the controller's)
    neither break the page nor run: they come back as text."""
    link = "l1</script><b>x"
    urdf = stl_urdf(
        tmp_path, l1=link.replace("<", "&lt;").replace(">", "&gt;"), tool="tool&lt;/script&gt;"
    )
    arm = load_arm(urdf, name=MARKUP)
    result = synthetic_result(arm, duration=0.5, controller=MARKUP)
    path = playback.write_html(result, arm, tmp_path / "markup.html")
    text = path.read_text()
    assert text.count("</script>") == 4  # the page's own four script elements, no more
    loaded = LoadedPage(chromium, path.resolve().as_uri())
    try:
        assert loaded.evaluate("window.pwned") is None and loaded.errors == []
        meta = json.loads(loaded.evaluate("document.getElementById('dobac-playback').textContent"))
        assert meta["robot"] == MARKUP and meta["controller"] == MARKUP
        assert meta["tool_frame"] == "tool</script>"
        assert any(n.startswith(link) for n in meta["visuals"].values())
        legend = loaded.evaluate("document.getElementById('dobac-legend').textContent")
        assert MARKUP in legend and "tool</script>" in legend
        assert MARKUP in loaded.evaluate("document.title")
    finally:
        loaded.close()


def test_a_page_that_cannot_load_says_so(chromium, tmp_path, two_link):  # noqa: F811
    text = playback.build_page(synthetic_result(two_link, duration=0.3), two_link)
    page_, commands = text.split('id="dobac-commands"', 1)
    not_gzip = base64.b64encode(b"not gzip").decode()
    commands = re.sub('"animation":"[^"]*"', f'"animation":"{not_gzip}"', commands)
    broken = tmp_path / "broken.html"
    broken.write_text(f'{page_}id="dobac-commands"{commands}')
    loaded = LoadedPage(chromium, broken.resolve().as_uri(), ready="")
    try:
        loaded.page.wait_for_selector("#dobac-error", timeout=30_000)
        assert "playback failed to load" in loaded.evaluate(
            "document.getElementById('dobac-error').textContent"
        )
        assert loaded.evaluate("window.dobacReady") is None
    finally:
        loaded.close()


# --------------------------------------------------------------------------- without a browser


def test_recording_the_scene_starts_and_connects_nothing(stl_arm):
    """Pinocchio's MeshcatVisualizer draws into our Recorder: no server process, no
    socket, no thread is left (meshcat.Visualizer with a window starts none)."""
    me = psutil.Process()

    def alive_children() -> set[int]:  # (a browser of other tests may reap its own meanwhile)
        return {c.pid for c in me.children(recursive=True) if c.is_running()}

    before = (alive_children(), me.net_connections(kind="all"), threading.active_count())
    drawn = scene.ArmScene(stl_arm)
    drawn.placements(stl_arm.q_home)
    assert drawn.objects and drawn.nodes
    after = (alive_children(), me.net_connections(kind="all"), threading.active_count())
    assert after[0] <= before[0]  # no new process
    assert after[1:] == before[1:]  # no new socket, no new thread


def test_frame_indices(two_link):
    result = synthetic_result(two_link, duration=1.0, dt=0.003)
    times, idx = animation.frame_indices(result, 30.0)
    np.testing.assert_allclose(times, np.arange(len(times)) / 30.0)
    assert times[-1] <= result.t[-1] < times[-1] + 1 / 30.0
    nearest = np.abs(result.t[None, :] - times[:, None]).argmin(axis=1)
    np.testing.assert_array_equal(idx, nearest)
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ConfigError):
            animation.frame_indices(result, bad)


def test_decompose_splits_as_three_js(rng):
    """position, quaternion and scale recompose into the placement, mirrors included."""
    for scale in ([1, 1, 1], [2, 1.5, 1], [1, -2, 1.5], [-1, -1, -1], [0.1, 3, -0.5]):
        M = pin.SE3.Random().homogeneous @ np.diag([*scale, 1.0])
        p, xyzw, s = animation.decompose(M)
        R = pin.Quaternion(np.array(xyzw)).toRotationMatrix()
        np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
        np.testing.assert_allclose(R @ np.diag(s), M[:3, :3], atol=1e-12)
        np.testing.assert_allclose(p, M[:3, 3])


def test_page_is_deterministic_and_its_uuids_stable(tmp_path, stl_arm):
    result = synthetic_result(stl_arm, duration=0.5)
    again = load_arm(stl_arm.urdf)  # another load of the same arm
    a = playback.build_page(result, stl_arm)
    assert a == playback.build_page(result, again)
    uuids = []

    def collect(x):
        if isinstance(x, dict):
            uuids.extend(v for k, v in x.items() if k == "uuid")
            [collect(v) for v in x.values()]
        elif isinstance(x, list):
            [collect(v) for v in x]

    blobs = page_blobs(a)
    collect(blobs)
    assert uuids and all(uuid.UUID(u).version == 5 for u in uuids)  # none of meshcat's uuid1
    assert len(set(uuids)) == len(uuids)


def test_write_html_is_self_contained(tmp_path, two_link):
    result = synthetic_result(two_link, duration=0.5)
    path = playback.write_html(result, two_link, tmp_path / "p.html")
    text = path.read_text()
    assert (
        "<script src" not in text
        and "<link" not in text
        and "fetch(" not in text.split("</script>", 1)[1]
    )
    assert page.meshcat_bundle() in text
    assert list(tmp_path.iterdir()) == [path]  # written atomically: no temporary left


def test_meshes_are_embedded_once(stl_arm, tmp_path):
    """The STL file's bytes are in the page, in the robot's objects only (the ghost is
    cloned from them in the page), each geometry at its own node."""
    text = playback.build_page(synthetic_result(stl_arm, duration=0.3), stl_arm)
    blobs, meta = page_blobs(text), page_meta(text)
    stl = (Path(stl_arm.urdf).parent / "tetra.stl").read_bytes()
    files = [c for c in blobs["objects"] if stl in umsgpack.packb(c)]
    assert len(files) == 2  # the scaled and the mirrored mesh
    assert all(c["path"].startswith("/meshcat/robot/visuals/") for c in blobs["objects"])
    assert [c["path"] for c in blobs["objects"]] == list(meta["visuals"])
    assert meta["ghost"]["pairs"] == [[p, ghost_path(p)] for p in meta["visuals"]]
    assert {a["path"] for a in blobs["animation"]["animations"]} == {
        *meta["visuals"],
        *map(ghost_path, meta["visuals"]),
    }


def test_without_ghost_or_paths(two_link):
    text = playback.build_page(
        synthetic_result(two_link, duration=0.3), two_link, ghost=False, paths=False
    )
    blobs, meta = page_blobs(text), page_meta(text)
    assert meta["roots"] == {"robot": "/meshcat/robot", "ghost": None, "paths": None}
    assert meta["ghost"]["pairs"] == []
    paths = [c.get("path", "") for c in blobs["scene"]] + [
        a["path"] for a in blobs["animation"]["animations"]
    ]
    assert not any(p.startswith(("/meshcat/ghost", "/meshcat/paths")) for p in paths)


def test_script_json_escapes_markup():
    text = page.script_json({"a": "</script><!--&\u2028\u2029"})
    assert not any(c in text for c in "<>&\u2028\u2029")
    assert json.loads(text) == {"a": "</script><!--&\u2028\u2029"}


def test_result_of_another_arm_is_refused(tmp_path, two_link, single_link):
    with pytest.raises(ConfigError, match="nq"):
        playback.write_html(synthetic_result(two_link), single_link, tmp_path / "x.html")


def test_arm_without_visuals_is_drawn_as_a_stick_figure(two_link):
    bare = dp.Arm(two_link.model, name="bare", tool_frame=two_link.tool_frame)
    drawn = scene.ArmScene(bare)
    joints = {g.parentJoint for g in drawn.geometry_model.geometryObjects}
    assert joints == {1, 2}  # joint 1 sits at the base's origin: no rod from the base
    assert set(drawn.nodes.values()) >= {"joint1_joint", "joint2_joint", "joint2_link", "tool"}
    meta = page_meta(playback.build_page(synthetic_result(bare, duration=0.3), bare))
    assert "/meshcat/robot/visuals/joint2_joint" in meta["visuals"]


def test_undrawable_visuals_warn_and_fall_back_to_a_stick_figure(two_link):
    gmodel = pin.GeometryModel()
    triangle = coal.TriangleP(np.zeros(3), np.array([0.1, 0, 0]), np.array([0, 0.1, 0]))
    gmodel.addGeometryObject(pin.GeometryObject("flat", 1, pin.SE3.Identity(), triangle))
    arm = dp.Arm(two_link.model, name="odd", tool_frame=two_link.tool_frame, visual_model=gmodel)
    with pytest.warns(UserWarning, match="odd: cannot draw the visuals flat"):
        drawn = scene.ArmScene(arm)
    assert "tool" in drawn.nodes.values()


def test_arm_loaded_without_visuals_gets_them_from_its_urdf(two_link):
    arm = dp.Arm(two_link.model, name="no_visuals", urdf=two_link.urdf)
    assert arm.visual_model is None
    assert list(scene.ArmScene(arm).nodes.values()) == [
        g.name for g in load_arm("two_link_planar").visual_model.geometryObjects
    ]


def test_playback_path(tmp_path):
    assert playback.playback_path(tmp_path / "a.html", ["x"]) == tmp_path / "a.html"
    assert playback.playback_path(tmp_path / "a.html", ["x", "y"]) == tmp_path / "a.html"
    assert playback.playback_path(tmp_path, ["x"]) == tmp_path / "x.html"
    assert playback.playback_path(tmp_path, ["x", "y"]) == tmp_path / "playback.html"
    assert playback.playback_path(tmp_path / "new_dir", ["x"]) == tmp_path / "new_dir" / "x.html"


def test_write_html_runs_writes_one_page_of_every_run(tmp_path, two_link):
    results = {n: synthetic_result(two_link, duration=0.2, controller=n) for n in ("a", "b")}
    written = playback.write_html_runs(results, two_link, tmp_path / "out")
    assert written == tmp_path / "out" / "playback.html"
    assert list((tmp_path / "out").iterdir()) == [written]
    meta = page_meta(written.read_text())
    assert [r["name"] for r in meta["runs"]] == ["a", "b"] and meta["controller"] == "a"
    with pytest.raises(ConfigError, match="at least one run"):
        playback.build_runs_page({}, two_link)


def test_a_page_of_several_runs_holds_the_meshes_once(stl_arm):
    """Three runs in one page: the robot's objects (the meshes) are the single run's, once
    each in the file; each run adds only its animation and its paths, and its animation
    is its own (its sample placements, not the first run's)."""
    runs = {
        n: synthetic_result(stl_arm, duration=0.3, controller=n, seed=k)
        for k, n in enumerate(("controller1", "pd", "oracle"))
    }
    one = playback.build_page(runs["controller1"], stl_arm)
    three = playback.build_runs_page(runs, stl_arm)
    blobs_one, blobs_three = raw_blobs(one), raw_blobs(three)
    assert blobs_three["objects"] == blobs_one["objects"]
    assert all(three.count(b) == 1 for b in blobs_three["objects"])
    stl = (Path(stl_arm.urdf).parent / "tetra.stl").read_bytes()
    meshes = sum(len(b) for b in blobs_one["objects"])
    extra = sum(len(b["animation"]) + sum(map(len, b["scene"])) for b in blobs_three["runs"][1:])
    meta_extra = len(json.dumps(page_meta(three))) - len(json.dumps(page_meta(one)))
    assert len(three) - len(one) < extra + meta_extra + 2000  # the picker and separators
    assert sum(stl in umsgpack.packb(decode(b)) for b in blobs_three["objects"]) == 2
    assert len(blobs_three["runs"]) == 3 and meshes > 0
    animations = [page_blobs(three, k)["animation"]["animations"] for k in range(3)]
    assert animations[0] == page_blobs(one)["animation"]["animations"]
    assert animations[1] != animations[0] and animations[2] != animations[1]


def test_switching_runs_shows_the_other_run_at_the_same_time(chromium, stl_arm, tmp_path):  # noqa: F811
    """The page lists the runs; picking another at a time t puts every geometry at that
    run's placement at t (Pinocchio's oMg), keeps the time and the camera, and swaps the
    legend and the paths; ``#<run>`` opens on that run."""
    names = ("controller1", "pd", "oracle")
    runs = {
        n: synthetic_result(stl_arm, duration=1.0, controller=n, seed=k)
        for k, n in enumerate(names)
    }
    path = playback.write_html_runs(runs, stl_arm, tmp_path / "runs.html", fps=20)
    gmodel = scene.ArmScene(stl_arm).geometry_model
    loaded = LoadedPage(chromium, path.resolve().as_uri())
    try:
        meta = json.loads(loaded.evaluate("document.getElementById('dobac-playback').textContent"))
        listed = loaded.evaluate(
            "Array.from(document.querySelectorAll('#dobac-run option')).map((o) => o.textContent)"
        )
        assert listed == list(names) and loaded.evaluate("window.dobacRun") == 0
        k = 13
        t, i = meta["runs"][0]["times"][k], meta["runs"][0]["sample_index"][k]
        loaded.evaluate(JS_SEEK, t)
        camera = loaded.evaluate("viewer.camera.position.toArray()")
        before = world_matrices(loaded, list(meta["visuals"]))
        for run, name in ((2, "oracle"), (1, "pd")):
            loaded.page.select_option("#dobac-run", str(run))
            loaded.page.wait_for_function(f"window.dobacReady && window.dobacRun === {run}")
            assert loaded.evaluate("viewer.animator.actions[0].time") == pytest.approx(t)
            expected = geometry_placements(stl_arm.model, gmodel, runs[name].q[i])
            got = world_matrices(loaded, list(meta["visuals"]))
            for (p, geometry), M in zip(meta["visuals"].items(), got, strict=True):
                np.testing.assert_allclose(M, expected[geometry], atol=FK_TOL, err_msg=p)
            legend = loaded.evaluate("document.getElementById('dobac-legend').textContent")
            assert legend.startswith(f"stl_arm \u00b7 {name} \u00b7 1 s")
            end = loaded.evaluate("""() => Array.from(viewer.scene_tree.find(["meshcat",
              "paths", "end_effector", "<object>"]).object.geometry.attributes.position.array
              .slice(-3))""")
            np.testing.assert_allclose(
                end, scene.tool_positions(stl_arm, runs[name].q[[-1]])[0], atol=FK_TOL
            )
        moved = max(np.abs(a - b).max() for a, b in zip(before, got, strict=True))
        assert moved > 1e-2  # another run: another pose at the same time
        assert loaded.evaluate("viewer.camera.position.toArray()") == camera
        assert loaded.errors == []
    finally:
        loaded.close()
    opened = LoadedPage(chromium, path.resolve().as_uri() + "#oracle")
    try:
        assert opened.evaluate("[window.dobacRun, document.getElementById('dobac-run').value]") == [
            2,
            "2",
        ]
    finally:
        opened.close()


# --------------------------------------------------------------------------- the command line


def play_parser():
    parser = Parser(prog="dobac-pin")
    sub = parser.add_subparsers(dest="command", parser_class=Parser)
    add_play_parser(sub)
    sim = sub.add_parser("simulate")
    sim.add_argument("--robot")
    add_playback_options(sim)
    return parser


def test_play_writes_html_beside_the_result(tmp_path, two_link, capsys):
    result = synthetic_result(two_link, duration=0.5)
    result.save(tmp_path / "run.npz")
    args = play_parser().parse_args(["play", str(tmp_path / "run.npz"), "--fps", "10"])
    assert args.func(args) == 0
    html = tmp_path / "run.html"
    meta = json.loads(
        html.read_text()
        .split('id="dobac-playback" type="application/json">')[1]
        .split("</script>")[0]
    )
    assert meta["fps"] == 10 and meta["robot"] == "two_link_planar"
    assert "wrote" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv, error",
    [
        (["play", "missing.npz"], "is not a file"),
        (["play", "{npz}", "--robot", "single_link"], "nq = 1, the result nq = 2"),
        (["play", "{npz}", "--robot", "no_such_robot"], "unknown robot"),
        (["play", "{npz}", "--html", "x.html", "--zmq-url", "tcp://127.0.0.1:1"], "--zmq-url"),
        (["play", "{npz}", "--fps", "0"], "--fps"),
        (["play", "{npz}", "--speed", "-1"], "--speed"),
        (["play", "{npz}", "--html", "x.html", "--meshcat"], "not allowed"),
        (["play", "{bad}"], "not a dobac_pin result"),
        (["play", "{orphan}"], "--robot"),
    ],
)
def test_play_bad_input_raises_dobac_errors(tmp_path, two_link, argv, error, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = synthetic_result(two_link, duration=0.2)
    result.save(tmp_path / "run.npz")
    orphan = synthetic_result(two_link, duration=0.2)
    orphan.meta, orphan.robot = {"robot": "my_lost_arm"}, "my_lost_arm"
    orphan.save(tmp_path / "orphan.npz")
    (tmp_path / "bad.npz").write_bytes(b"not an npz")
    names = {"npz": "run.npz", "bad": "bad.npz", "orphan": "orphan.npz"}
    argv = [a.format(**names) for a in argv]
    with pytest.raises(DobacError, match=error):
        args = play_parser().parse_args(argv)
        args.func(args)


def test_play_reloads_a_urdf_arm_from_its_metadata(tmp_path, stl_arm, capsys):
    result = synthetic_result(stl_arm, duration=0.3)
    ns = argparse.Namespace(robot=stl_arm.urdf, lock=[], package_dir=[])
    result.meta.update(arm_meta(ns))
    result.meta["robot"] = "stl_arm"
    result.save(tmp_path / "stl.npz")
    args = play_parser().parse_args(
        ["play", str(tmp_path / "stl.npz"), "--html", str(tmp_path / "o.html")]
    )
    assert args.func(args) == 0 and (tmp_path / "o.html").is_file()


def test_after_simulate_writes_one_page_of_every_run_and_the_report(tmp_path, two_link, capsys):
    results = {
        n: synthetic_result(two_link, duration=0.3, controller=n) for n in ("controller1", "pd")
    }
    for n, r in results.items():
        r.save(tmp_path / f"{n}.npz")
    args = play_parser().parse_args(
        ["simulate", "--robot", "two_link_planar", "--html", str(tmp_path / "play.html")]
    )
    written = after_simulate(args, two_link, results, tmp_path)
    assert written == tmp_path / "play.html"
    assert [r["name"] for r in page_meta(written.read_text())["runs"]] == list(results)
    assert not list(tmp_path.glob("play_*.html"))
    assert 'href="play.html"' in (tmp_path / "report.html").read_text()
    assert "playback of controller1, pd" in capsys.readouterr().out


# --------------------------------------------------------------------------- the report


RUN = {
    "controller": "controller1",
    "Mz": [0.00123, 0.0456],
    "mu": [1e-4, 2e-4],
    "sigma": [3e-5, 4e-5],
    "saturated_fraction": 0.0,
    "file": "controller1.npz",
}
METRICS = {
    "simulate": {
        "robot": "two_link_planar",
        "window_s": 10.0,
        "duration_s": 20.0,
        "dt_s": 5e-4,
        "runs": {
            "controller1": RUN,
            "oracle": {"controller": "oracle", "error": "diverged at t = 1 s"},
        },
    },
    "paper": {
        "scenario": "paper_simulation",
        "runs": {"controller1": RUN},
        "paper": {"Mz": {"controller1": [0.0009, 0.0058]}, "unit": "rad"},
    },
    "payload": {
        "scenario": "paper_payload",
        "runs": {
            "controller1_mp0": {
                **RUN,
                "payload_kg": 0.0,
                "Mz": [0.002],
                "mu": [1e-4],
                "sigma": [1e-5],
            },
            "controller1_mp2": {
                **RUN,
                "payload_kg": 2.0,
                "Mz": [0.003],
                "mu": [1e-4],
                "sigma": [1e-5],
            },
        },
    },
    "any_arm": {
        "scenario": "any_arm",
        "arms": {
            "ur5": {
                "robot": "ur5",
                "locked": [],
                "joints": ["shoulder", "elbow"],
                "runs": {"dobac": RUN},
            }
        },
    },
}


@pytest.mark.parametrize("layout", list(METRICS))
def test_report_reads_every_metrics_layout(tmp_path, layout, two_link):
    (tmp_path / "metrics.json").write_text(json.dumps(METRICS[layout]))
    synthetic_result(two_link, duration=0.2).save(tmp_path / "controller1.npz")
    page = write_report(tmp_path).read_text()
    assert all(f"<b>{k}</b> [rad]" in page for k in ("Mz", "mu", "sigma"))
    mz = "0.002" if layout == "payload" else "0.00123"
    assert f"<td>{mz}</td>" in page or f"<td>{mz}<span class='paper'>" in page
    if layout == "simulate":
        assert "diverged at t = 1 s" in page and "<th>joint1</th>" in page  # names from the .npz
    if layout == "paper":  # each joint's paper Mz beside ours, with the ratio
        assert "paper 0.0009 &middot; &times;1.4" in page and "paper 0.0058" in page
    if layout == "payload":
        assert "payload [kg]" in page
    if layout == "any_arm":
        assert "<h3>ur5</h3>" in page and "<th>shoulder</th>" in page


def test_report_without_metrics_and_bad_folder(tmp_path):
    assert "No metrics.json" in write_report(tmp_path).read_text()
    with pytest.raises(DobacError):
        write_report(tmp_path / "missing")
    (tmp_path / "metrics.json").write_text("{not json")
    with pytest.raises(DobacError, match="not readable JSON"):
        write_report(tmp_path)


def test_report_page_in_the_browser(tmp_path, chromium, two_link):  # noqa: F811
    (tmp_path / "metrics.json").write_text(json.dumps(METRICS["paper"]))
    result = synthetic_result(two_link, duration=0.5)
    plots.plot_tracking(result, tmp_path / "tracking.png")
    playback.write_html(result, two_link, tmp_path / "controller1.html")
    loaded = LoadedPage(chromium, write_report(tmp_path).resolve().as_uri(), ready="")
    try:
        assert [u for u in loaded.requests if not u.startswith(("file:", "data:"))] == []
        assert loaded.errors == []
        sizes = loaded.evaluate(
            "Array.from(document.images).map((i) => [i.naturalWidth, i.complete])"
        )
        assert sizes and all(w > 100 and ok for w, ok in sizes)  # the figure really decodes
        href = loaded.evaluate("document.querySelector('ul.files a').href")
        assert href == (tmp_path / "controller1.html").resolve().as_uri()
    finally:
        loaded.close()


def test_play_through_the_command_line(tmp_path, two_link, capsys):
    synthetic_result(two_link, duration=0.3).save(tmp_path / "run.npz")
    assert cli.main(["play", str(tmp_path / "run.npz"), "--fps", "12"]) == 0
    assert (tmp_path / "run.html").is_file()
    capsys.readouterr()
    assert cli.main(["play", str(tmp_path / "nothing.npz")]) == 2
    assert cli.main(["play", str(tmp_path / "run.npz"), "--fps", "-3"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("dobac-pin: error: ") for line in err)
    assert "is not a file" in err[0] and "--fps" in err[1]


def test_play_puts_several_results_in_one_page(tmp_path, two_link, stl_arm, capsys):
    for k, n in enumerate(("controller1", "pd")):
        synthetic_result(two_link, duration=0.3, controller=n, seed=k).save(tmp_path / f"{n}.npz")
    npz = [str(tmp_path / "controller1.npz"), str(tmp_path / "pd.npz")]
    assert cli.main(["play", *npz, "--fps", "10"]) == 0
    page_ = tmp_path / "playback.html"
    assert [r["name"] for r in page_meta(page_.read_text())["runs"]] == ["controller1", "pd"]
    assert "2 runs: controller1, pd" in capsys.readouterr().out
    synthetic_result(stl_arm, duration=0.3).save(tmp_path / "other.npz")
    assert cli.main(["play", npz[0], str(tmp_path / "other.npz")]) == 2
    assert cli.main(["play", *npz, "--meshcat"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("dobac-pin: error: ") for line in err)
    assert "one page plays runs of one arm" in err[0] and "one result at a time" in err[1]
