"""dobac_pin.model.meshes: a URDF's visual meshes loaded one by one, package:// found
above the URDF without --package-dir, and a missing or unreadable mesh named in a warning
and drawn as a box while every other mesh still loads.

The arm is example-robot-data's UR5, copied into a ROS-style tree
``ur_description/{urdf/ur5.urdf, meshes/ur5/visual/*.dae}`` with ``package://ur_description``
mesh URIs.
"""

from __future__ import annotations

import shutil
import warnings
from pathlib import Path

import coal
import example_robot_data
import numpy as np
import pytest
from browser import synthetic_result

import dobac_pin as dp
from dobac_pin.cli import main
from dobac_pin.model import load_arm
from dobac_pin.model.meshes import STAND_IN_RGBA, MeshWarning, resolve_mesh
from dobac_pin.viz import scene

ERD_UR = Path(example_robot_data.getModelPath("ur_description/urdf/ur5_robot.urdf"))
ERD_URDF = ERD_UR / "ur_description" / "urdf" / "ur5_robot.urdf"
MESHES = ("base", "shoulder", "upperarm", "forearm", "wrist1", "wrist2", "wrist3")
MISSING = "wrist2"  # the mesh deleted: link wrist_2_link


def ur5_tree(root: Path, package: str = "ur_description") -> Path:
    """UR5's URDF and visual meshes under root/PACKAGE; returns the URDF's path."""
    visual = root / package / "meshes" / "ur5" / "visual"
    shutil.copytree(ERD_URDF.parents[1] / "meshes" / "ur5" / "visual", visual)
    text = ERD_URDF.read_text().replace(
        "package://example-robot-data/robots/ur_description/", "package://ur_description/"
    )
    urdf = root / package / "urdf" / "ur5.urdf"
    urdf.parent.mkdir(parents=True)
    urdf.write_text(text)
    return urdf


def load_quietly(source, **kwargs) -> tuple[dp.Arm, list[str]]:
    """The arm and the MeshWarning messages its loading gave."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        arm = load_arm(source, **kwargs)
    return arm, [str(w.message) for w in caught if issubclass(w.category, MeshWarning)]


def mesh_paths(arm: dp.Arm) -> dict[str, str]:
    return {g.name: g.meshPath for g in arm.visual_model.geometryObjects}


@pytest.fixture(scope="module")
def complete(tmp_path_factory) -> Path:
    return ur5_tree(tmp_path_factory.mktemp("complete"))


@pytest.fixture(scope="module")
def one_missing(tmp_path_factory) -> Path:
    urdf = ur5_tree(tmp_path_factory.mktemp("one_missing"))
    (urdf.parents[1] / "meshes" / "ur5" / "visual" / f"{MISSING}.dae").unlink()
    return urdf


def test_package_is_found_above_the_urdf_without_package_dir(complete):
    arm, messages = load_quietly(complete)
    assert messages == []
    visual = complete.parents[1] / "meshes" / "ur5" / "visual"
    assert sorted(mesh_paths(arm).values()) == sorted(str(visual / f"{m}.dae") for m in MESHES)


def test_one_missing_mesh_is_named_and_every_other_one_loads(one_missing):
    arm, messages = load_quietly(one_missing)
    assert len(messages) == 1
    message = messages[0]
    assert f"package://ur_description/meshes/ur5/visual/{MISSING}.dae" in message
    assert "link wrist_2_link" in message and "1 of 7" in message
    assert str(one_missing.parents[1]) in message  # where the package was found
    visual = one_missing.parents[1] / "meshes" / "ur5" / "visual"
    paths = mesh_paths(arm)
    assert len(paths) == 7
    for m in MESHES:
        if m != MISSING:
            assert str(visual / f"{m}.dae") in paths.values()
    stand_in = next(g for g in arm.visual_model.geometryObjects if g.name.startswith("wrist_2"))
    assert isinstance(stand_in.geometry, coal.Box)
    np.testing.assert_allclose(stand_in.meshColor, STAND_IN_RGBA)
    # The box spans the link from its origin to its child joint (wrist_3_joint, 0.09465 m
    # along z), padded on each side.
    size = 2 * np.asarray(stand_in.geometry.halfSide)
    assert size[2] > 0.09465 and size[0] == pytest.approx(size[1])


def test_the_scene_draws_the_loaded_meshes_and_the_box(one_missing):
    arm, _ = load_quietly(one_missing)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the scene draws every geometry: no warning
        drawn = scene.ArmScene(arm)
    assert sorted(drawn.nodes.values()) == sorted(g.name for g in arm.visual_model.geometryObjects)
    kinds = sorted(c["object"]["object"]["type"] for c in drawn.objects)
    assert kinds.count("Mesh") == 1 and kinds.count("_meshfile_object") == 6


def test_a_package_not_found_says_what_to_pass(tmp_path, complete):
    urdf = tmp_path / "elsewhere" / "ur5.urdf"
    urdf.parent.mkdir()
    shutil.copy(complete, urdf)
    arm, messages = load_quietly(urdf)
    assert len(messages) == 1
    assert "7 of 7" in messages[0] and "no folder 'ur_description'" in messages[0]
    assert "--package-dir DIR" in messages[0]
    assert all(isinstance(g.geometry, coal.Box) for g in arm.visual_model.geometryObjects)
    # ... and passing it finds them.
    arm, messages = load_quietly(urdf, package_dirs=[str(complete.parents[2])])
    assert messages == []
    assert all(p.endswith(".dae") for p in mesh_paths(arm).values())


def test_an_unreadable_mesh_is_named_as_such(tmp_path):
    urdf = ur5_tree(tmp_path)
    (urdf.parents[1] / "meshes" / "ur5" / "visual" / "forearm.dae").write_text("not a mesh")
    arm, messages = load_quietly(urdf)
    assert len(messages) == 1
    assert "unreadable" in messages[0] and "forearm.dae (link forearm_link)" in messages[0]
    assert sum(isinstance(g.geometry, coal.Box) for g in arm.visual_model.geometryObjects) == 1


def test_a_package_folder_named_otherwise_is_found_by_its_contents(tmp_path):
    urdf = ur5_tree(tmp_path, package="my_ur5_copy")
    arm, messages = load_quietly(urdf)
    assert messages == []
    assert all(str(tmp_path / "my_ur5_copy") in p for p in mesh_paths(arm).values())


def test_resolution_order(tmp_path, monkeypatch):
    urdf = tmp_path / "robot" / "urdf" / "r.urdf"
    (tmp_path / "robot" / "meshes").mkdir(parents=True)
    urdf.parent.mkdir()
    urdf.write_text("<robot/>")
    local = tmp_path / "robot" / "meshes" / "a.stl"
    local.write_text("solid a\nendsolid a\n")
    assert resolve_mesh("../meshes/a.stl", urdf).path == local
    assert resolve_mesh(f"file://{local}", urdf).path == local
    assert resolve_mesh("package://robot/meshes/a.stl", urdf).how == "parent"
    given = tmp_path / "given" / "robot" / "meshes" / "a.stl"
    given.parent.mkdir(parents=True)
    given.write_text("solid a\nendsolid a\n")
    res = resolve_mesh("package://robot/meshes/a.stl", urdf, [str(tmp_path / "given")])
    assert (res.path, res.how) == (given, "given")  # --package-dir comes first
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path / "given"))
    assert resolve_mesh("package://robot/meshes/a.stl", urdf).how == "ROS_PACKAGE_PATH"
    assert resolve_mesh("package://robot/meshes/b.stl", urdf).path is None


def test_the_command_line_warns_in_one_line(one_missing, tmp_path, capsys):
    arm, _ = load_quietly(one_missing)
    npz = synthetic_result(arm, duration=0.2).save(tmp_path / "run.npz")
    out = tmp_path / "run.html"
    code = main(["play", str(npz), "--robot", str(one_missing), "--html", str(out)])
    err = capsys.readouterr().err
    assert code == 0 and out.is_file()
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("dobac-pin: warning: ur5: 1 of 7 visual meshes")
    assert f"{MISSING}.dae" in lines[0]
