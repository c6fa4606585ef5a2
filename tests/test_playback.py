"""Static playback (dobac_pin.playback), the report page (dobac_pin.html_report) and the
``play`` command (dobac_pin.playback_cli), checked in a real headless Chromium.

The browser tests read the three.js scene of the page (``viewer.scene_tree``) with
``page.evaluate`` and compare it with Pinocchio's forward kinematics; they skip only when
Debian's /usr/bin/chromium is missing (CI installs it).
"""

from __future__ import annotations

import argparse
import base64
import io
import json
import math
import struct
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from browser import chromium_context, synthetic_result  # noqa: E402, I001

import dobac_pin as dp
from dobac_pin import playback
from dobac_pin.exceptions import ConfigError, DobacError
from dobac_pin.html_report import write_report
from dobac_pin.playback_cli import add_play_parser, add_playback_options, after_simulate, arm_meta
from dobac_pin.robots import load_arm

FK_TOL = 1e-4  # [m] and [-] (rotation matrix entries)


# --------------------------------------------------------------------------- runs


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
    <parent link="base"/><child link="l1"/><origin xyz="0 0 0.05"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="50" velocity="5"/>
  </joint>
  <link name="l1">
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
    <parent link="l1"/><child link="l2"/><origin xyz="0.4 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="50" velocity="5"/>
  </joint>
  <link name="l2">
    <inertial>
      <origin xyz="0.1 0 0"/><mass value="0.5"/>
      <inertia ixx="0.005" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual><geometry><mesh filename="{stl}" scale="2 1.5 1"/></geometry></visual>
    <visual><origin xyz="0.25 0 0"/><geometry><sphere radius="0.04"/></geometry></visual>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="l2"/><child link="tool"/><origin xyz="0.3 0 0"/>
  </joint>
  <link name="tool"/>
</robot>
"""


@pytest.fixture(scope="module")
def stl_arm(tmp_path_factory) -> dp.Arm:
    folder = tmp_path_factory.mktemp("stl_arm")
    stl = write_stl(folder / "tetra.stl")
    urdf = folder / "stl_arm.urdf"
    urdf.write_text(STL_URDF.format(stl=stl))
    return load_arm(urdf)


def arm_for(name: str, request) -> dp.Arm:
    return request.getfixturevalue("stl_arm") if name == "stl_arm" else load_arm(name)


# --------------------------------------------------------------------------- browser


@pytest.fixture(scope="module")
def chromium():
    """One headless Chromium for the module (Debian's; Playwright downloads nothing)."""
    with chromium_context() as context:
        yield context


class LoadedPage:
    """A page with every request it made and every error it logged."""

    def __init__(self, context, url: str, ready: str = "window.dobacReady === true") -> None:
        self.page = context.new_page()
        self.requests: list[str] = []
        self.errors: list[str] = []
        self.page.on("request", lambda r: self.requests.append(r.url))
        self.page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.page.goto(url)
        if ready:
            self.page.wait_for_function(ready, timeout=90_000)

    def evaluate(self, script: str, arg=None):
        return self.page.evaluate(script, arg)

    def close(self) -> None:
        self.page.close()


JS_MATRICES = """(paths) => {
  const scene = viewer.scene;
  scene.updateMatrixWorld(true);
  const toWorld = scene.matrixWorld.clone().invert();  // the scene root turns z-up into y-up
  return paths.map((p) => {
    const node = viewer.scene_tree.find(p.split("/").filter((x) => x.length > 0)).object;
    return node.matrixWorld.clone().premultiply(toWorld).elements;
  });
}"""

JS_SEEK = "(t) => { viewer.animator.pause(); viewer.animator.seek(t); viewer.set_dirty(); }"
JS_CAPTURE = "() => viewer.capture_image()"
JS_ROBOT_VISIBLE = """(v) => { viewer.scene_tree.find(["meshcat", "robot"]).object.visible = v;
  viewer.set_dirty(); }"""


def world_matrices(loaded: LoadedPage, paths: list[str]) -> list[np.ndarray]:
    return [np.array(m).reshape(4, 4).T for m in loaded.evaluate(JS_MATRICES, paths)]


def capture(loaded: LoadedPage) -> np.ndarray:
    from PIL import Image

    uri = loaded.evaluate(JS_CAPTURE)
    img = Image.open(io.BytesIO(base64.b64decode(uri.split(",", 1)[1]))).convert("RGBA")
    return np.asarray(img, dtype=np.int16)


def changed_share(a: np.ndarray, b: np.ndarray, threshold: int = 10) -> float:
    """Share of pixels where some channel differs by more than ``threshold`` (of 255)."""
    return float(np.mean(np.abs(a - b).max(axis=2) > threshold))


ROBOTS = ["two_link_planar", "ur5", "stl_arm"]


@pytest.fixture(scope="module", params=ROBOTS)
def played(request, chromium, tmp_path_factory):
    """(loaded page, arm, result, meta) of a playback file of each robot."""
    name = request.param
    arm = arm_for(name, request)
    if name == "two_link_planar":
        _, result = request.getfixturevalue("paper_run_controller1")  # a real closed-loop run
    else:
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
def test_seeking_puts_links_at_forward_kinematics(played, where):
    loaded, arm, result, meta = played
    k = int(round(where * (meta["frames"] - 1)))
    t, i = meta["times"][k], meta["sample_index"][k]
    assert abs(result.t[i] - t) <= result.dt / 2 + 1e-12  # the nearest sample
    loaded.evaluate(JS_SEEK, t)
    model, data = arm.model, arm.model.createData()
    gdata = arm.visual_model.createData() if arm.visual_model is not None else None
    for root, q in (("robot", result.q[i]), ("ghost", result.q_ref[i])):
        pin.forwardKinematics(model, data, q)
        joints = {p.replace("/robot/", f"/{root}/"): n for p, n in meta["joints"].items()}
        got = world_matrices(loaded, list(joints))
        for (path, name), M in zip(joints.items(), got, strict=True):
            np.testing.assert_allclose(
                M, data.oMi[model.getJointId(name)].homogeneous, atol=FK_TOL, err_msg=path
            )
        if gdata is not None:
            pin.updateGeometryPlacements(model, data, arm.visual_model, gdata)
            visuals = {p.replace("/robot/", f"/{root}/"): n for p, n in meta["visuals"].items()}
            got = world_matrices(loaded, list(visuals))
            for (path, name), M in zip(visuals.items(), got, strict=True):
                gid = arm.visual_model.getGeometryId(name)
                np.testing.assert_allclose(
                    M[:3, 3], gdata.oMg[gid].translation, atol=FK_TOL, err_msg=path
                )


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
        ends = playback.tool_positions(arm, qs[[0, -1]])
        np.testing.assert_allclose(first, ends[0], atol=1e-5)
        np.testing.assert_allclose(last, ends[1], atol=1e-5)
        assert count == min(len(qs), playback.MAX_PATH_POINTS)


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


def test_mesh_scale_reaches_the_page(played):
    loaded, arm, _, meta = played
    if arm.visual_model is None:
        pytest.skip("no visual model")
    for path, name in meta["visuals"].items():
        g = arm.visual_model.geometryObjects[arm.visual_model.getGeometryId(name)]
        if g.meshPath.lower().endswith((".stl", ".dae", ".obj")):
            js = "(p) => viewer.scene_tree.find(p.split('/').filter((x) => x)).object.scale"
            scale = loaded.evaluate(js + ".toArray()", path)
            np.testing.assert_allclose(scale, g.meshScale, rtol=1e-6)


# --------------------------------------------------------------------------- without a browser


def test_frame_indices(two_link):
    result = synthetic_result(two_link, duration=1.0, dt=0.003)
    times, idx = playback.frame_indices(result, 30.0)
    np.testing.assert_allclose(times, np.arange(len(times)) / 30.0)
    assert times[-1] <= result.t[-1] < times[-1] + 1 / 30.0
    nearest = np.abs(result.t[None, :] - times[:, None]).argmin(axis=1)
    np.testing.assert_array_equal(idx, nearest)
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ConfigError):
            playback.frame_indices(result, bad)


def test_write_html_is_self_contained(tmp_path, two_link):
    result = synthetic_result(two_link, duration=0.5)
    path = playback.write_html(result, two_link, tmp_path / "p.html")
    text = path.read_text()
    assert (
        "<script src" not in text
        and "<link" not in text
        and "fetch(" not in text.split("</script>", 1)[1]
    )
    assert playback.meshcat_bundle() in text
    assert list(tmp_path.iterdir()) == [path]  # written atomically: no temporary left


def test_result_of_another_arm_is_refused(tmp_path, two_link, single_link):
    with pytest.raises(ConfigError, match="nq"):
        playback.write_html(synthetic_result(two_link), single_link, tmp_path / "x.html")


def test_arm_without_visuals_is_drawn_as_a_stick_figure(two_link):
    bare = dp.Arm(two_link.model, name="bare", tool_frame=two_link.tool_frame)
    visuals = playback.robot_visuals(bare)
    assert {v.joint for v in visuals} == {1, 2}
    assert {v.name for v in visuals} >= {"joint1_joint", "joint2_joint", "joint2_link", "tool"}
    page = playback.build_page(synthetic_result(bare, duration=0.3), bare)
    assert "/meshcat/robot/joint2" in page


def test_arm_loaded_without_visuals_gets_them_from_its_urdf(two_link):
    assert two_link.visual_model is None  # load_builtin does not load visuals
    visuals = playback.robot_visuals(two_link)
    assert [v.name for v in visuals] == [
        g.name for g in load_arm("two_link_planar").visual_model.geometryObjects
    ]


def test_run_paths(tmp_path):
    assert playback.run_paths(tmp_path / "a.html", ["x"]) == {"x": tmp_path / "a.html"}
    assert playback.run_paths(tmp_path / "a.html", ["x", "y"]) == {
        "x": tmp_path / "a_x.html",
        "y": tmp_path / "a_y.html",
    }
    assert playback.run_paths(tmp_path, ["x"]) == {"x": tmp_path / "x.html"}
    assert playback.run_paths(tmp_path / "new_dir", ["x"]) == {"x": tmp_path / "new_dir" / "x.html"}


# --------------------------------------------------------------------------- the command line


def play_parser():
    from dobac_pin.cli import Parser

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


def test_after_simulate_writes_one_file_per_run_and_the_report(tmp_path, two_link, capsys):
    results = {
        n: synthetic_result(two_link, duration=0.3, controller=n) for n in ("controller1", "pd")
    }
    for n, r in results.items():
        r.save(tmp_path / f"{n}.npz")
    args = play_parser().parse_args(
        ["simulate", "--robot", "two_link_planar", "--html", str(tmp_path / "play.html")]
    )
    written = after_simulate(args, two_link, results, tmp_path)
    assert written == {n: tmp_path / f"play_{n}.html" for n in results}
    saved = dp.SimulationResult.load(tmp_path / "pd.npz")
    assert saved.meta["robot_source"] == "two_link_planar" and saved.meta["lock"] == []
    report = (tmp_path / "report.html").read_text()
    assert 'href="play_controller1.html"' in report and 'href="play_pd.html"' in report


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
    assert f"<td>{mz}</td>" in page
    if layout == "simulate":
        assert "diverged at t = 1 s" in page and "<th>joint1</th>" in page  # names from the .npz
    if layout == "paper":
        assert "0.0009, 0.0058" in page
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


def test_report_page_in_the_browser(tmp_path, chromium, two_link):
    from dobac_pin import plots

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
        href = loaded.evaluate("document.querySelector('a').href")
        assert href == (tmp_path / "controller1.html").resolve().as_uri()
    finally:
        loaded.close()


def wired_parser(monkeypatch):
    """cli.build_parser with the play command wired as cli.py wires it."""
    from dobac_pin import cli

    build = cli.build_parser

    def build_wired():
        parser = build()
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        if "play" not in sub.choices:
            add_play_parser(sub)
        return parser

    monkeypatch.setattr(cli, "build_parser", build_wired)
    return cli


def test_play_through_the_command_line(tmp_path, two_link, monkeypatch, capsys):
    cli = wired_parser(monkeypatch)
    synthetic_result(two_link, duration=0.3).save(tmp_path / "run.npz")
    assert cli.main(["play", str(tmp_path / "run.npz"), "--fps", "12"]) == 0
    assert (tmp_path / "run.html").is_file()
    capsys.readouterr()
    assert cli.main(["play", str(tmp_path / "nothing.npz")]) == 2
    assert cli.main(["play", str(tmp_path / "run.npz"), "--fps", "-3"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("dobac-pin: error: ") for line in err)
    assert "is not a file" in err[0] and "--fps" in err[1]
