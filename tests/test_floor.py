"""The floor (meshcat's /Grid) under the arm: under its base, or under its lowest point at
home when it hangs below its base, sized to its reach, in the offline page (its commands
and the scene Chromium draws) and in the live viewer.

The known arm hangs below its base: a 0.1 m thick base plate centred on the world origin
and a 0.05 m sphere 0.3 m below it, so its lowest point is at z = -0.35 m.
"""

from __future__ import annotations

import io

import numpy as np
import pinocchio as pin
import pytest
from browser import LoadedPage, chromium, synthetic_result  # noqa: F401 - a fixture
from test_playback import page_blobs

from dobac_pin.model import load_arm
from dobac_pin.viz import live, playback, scene

LOWEST = -0.35  # [m] the known arm's lowest point at home: sphere centre -0.3, radius 0.05
REACH = 0.3  # [m] its one joint offset

HANGING = """<robot name="hanging">
  <link name="base"><visual><geometry><box size="0.2 0.2 0.1"/></geometry></visual></link>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="l1"/><origin xyz="0 0 -0.3"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="5"/>
  </joint>
  <link name="l1">
    <inertial><mass value="1"/>
      <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><sphere radius="0.05"/></geometry></visual>
  </link>
</robot>
"""


@pytest.fixture(scope="module")
def hanging(tmp_path_factory):
    path = tmp_path_factory.mktemp("hanging") / "hanging.urdf"
    path.write_text(HANGING)
    return load_arm(path)


def grid_matrix(commands: list[dict]) -> np.ndarray:
    (cmd,) = [c for c in commands if c["type"] == "set_transform" and c["path"] == scene.GRID]
    return np.reshape(cmd["matrix"], (4, 4)).T


def test_the_page_puts_the_floor_at_the_lowest_point(hanging):
    M = grid_matrix(page_blobs(playback.build_page(synthetic_result(hanging), hanging))["scene"])
    assert M[2, 3] == pytest.approx(LOWEST)
    # Scaled to the reach: the smallest drawn half-size above 1.2 x 0.3 m, i.e. 0.5 m.
    assert M[0, 0] * scene.GRID_HALF == pytest.approx(0.5) and M[1, 1] == M[0, 0]


def test_an_arm_standing_on_its_base_gets_the_floor_at_the_base():
    arm = load_arm("two_link_planar")
    M = grid_matrix(scene.ArmScene(arm).floor_commands())
    data = arm.model.createData()
    pin.framesForwardKinematics(arm.model, data, arm.q_home)
    lowest_frame = min(f.translation[2] for f in data.oMf)
    assert M[2, 3] <= min(0.0, lowest_frame)  # under the base (the world origin) and joints
    # Its base is a 0.2 m tall cylinder centred 0.1 m below the origin: the floor is its bottom.
    assert M[2, 3] == pytest.approx(-0.2)


def test_the_live_viewer_sends_the_same_floor(hanging, monkeypatch):
    sent = []
    monkeypatch.setattr(live.LiveViewer, "send", lambda self, cmd: sent.append(cmd))
    with live.LiveViewer(hanging, out=io.StringIO()):
        pass
    assert grid_matrix(sent)[2, 3] == pytest.approx(LOWEST)


JS_FLOOR_AND_ARM = """(basePaths) => {
  const THREE = MeshCat.THREE, scene = viewer.scene;
  viewer.animator.pause(); viewer.animator.seek(0); scene.updateMatrixWorld(true);
  const toWorld = scene.matrixWorld.clone().invert();  // three.js y-up to the z-up world
  const node = (p) => viewer.scene_tree.find(p.split("/").filter((x) => x)).object;
  const lowest = (paths) => Math.min(...paths.map(
    (p) => new THREE.Box3().setFromObject(node(p), true).applyMatrix4(toWorld).min.z));
  const grid = node("/Grid").matrixWorld.clone().premultiply(toWorld);
  return {grid: new THREE.Vector3().setFromMatrixPosition(grid).z,
          arm: lowest(["/meshcat/robot"]), base: lowest(basePaths)};
}"""


@pytest.mark.parametrize("robot", ["hanging", "ur5"])
def test_chromium_draws_the_floor_under_the_arm(chromium, hanging, robot, tmp_path):  # noqa: F811
    """The hanging arm stands on the floor by its lowest point; UR5, whose wrist dips 5 cm
    below its base at home (q = 0), by its base."""
    arm = hanging if robot == "hanging" else load_arm(robot)
    result = synthetic_result(arm, duration=0.5)
    result.q[:] = arm.q_home  # the arm stays home: its drawn lowest point is home's
    path = playback.write_html(result, arm, tmp_path / f"{robot}.html")
    drawn = scene.ArmScene(arm)
    objects = {g.name: g for g in drawn.geometry_model.geometryObjects}
    base = [p for p, name in drawn.nodes.items() if objects[name].parentJoint == 0]
    loaded = LoadedPage(chromium, path.resolve().as_uri())
    got = loaded.evaluate(JS_FLOOR_AND_ARM, base)
    loaded.close()
    if robot == "hanging":
        assert got["grid"] == pytest.approx(got["arm"], abs=1e-4)
        assert got["grid"] == pytest.approx(LOWEST, abs=1e-4)
    else:
        assert got["grid"] == pytest.approx(got["base"], abs=1e-4)
        assert got["arm"] < got["base"] - 0.01  # the wrist is below: the base sets the floor
