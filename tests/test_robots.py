"""dobac_pin.robots: loading any arm (file, string, shipped or example-robot-data name),
mesh paths, locked joints, and the errors a user meets with a model that cannot be used."""

from __future__ import annotations

from pathlib import Path

import example_robot_data
import numpy as np
import pinocchio as pin
import pytest

import dobac_pin as dp
from dobac_pin import FloatingBaseError, JointNotFound, ModelError, RobotNotFound
from dobac_pin.model import builtin_urdf, check_mass_matrix, load_arm

PANDA_FINGERS = ("panda_finger_joint1", "panda_finger_joint2")

INERTIAL = (
    '<inertial><origin xyz="0.1 0 0"/><mass value="1.0"/>'
    '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>'
)


def revolute(name: str, parent: str, child: str, x: float = 0.0) -> str:
    return (
        f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{x} 0 0"/><axis xyz="0 0 1"/>'
        '<limit lower="-2" upper="2" effort="10" velocity="5"/></joint>'
    )


def urdf_text(links: dict[str, str], joints: list[str], name: str = "tmp_arm") -> str:
    body = "".join(f'<link name="{k}">{v}</link>' for k, v in links.items())
    return f'<robot name="{name}">{body}{"".join(joints)}</robot>'


TWO_LINK_STRING = urdf_text(
    {"base": "", "l1": INERTIAL, "l2": INERTIAL},
    [revolute("j1", "base", "l1"), revolute("j2", "l1", "l2", 0.2)],
)
# A moving link with no inertial: j2 carries nothing, M(q) is singular.
MASSLESS_STRING = urdf_text(
    {"base": "", "l1": INERTIAL, "l2": ""},
    [revolute("j1", "base", "l1"), revolute("j2", "l1", "l2", 0.2)],
)

# A valid ASCII STL (a tetrahedron), so the geometry loader really parses the mesh.
TETRAHEDRON_STL = """solid tet
facet normal 0 0 -1
outer loop
vertex 0 0 0
vertex 0 0.1 0
vertex 0.1 0 0
endloop
endfacet
facet normal 0 -1 0
outer loop
vertex 0 0 0
vertex 0.1 0 0
vertex 0 0 0.1
endloop
endfacet
facet normal -1 0 0
outer loop
vertex 0 0 0
vertex 0 0 0.1
vertex 0 0.1 0
endloop
endfacet
facet normal 1 1 1
outer loop
vertex 0.1 0 0
vertex 0 0.1 0
vertex 0 0 0.1
endloop
endfacet
endsolid tet
"""


@pytest.fixture(scope="module")
def ur5() -> dp.Arm:
    return load_arm("ur5")


@pytest.fixture(scope="module")
def panda() -> dp.Arm:
    """The 9-joint model as Pinocchio's parser builds it, finger 2 an independent joint
    (load_arm refuses its unlocked <mimic> finger: tests/test_model_validity.py)."""
    robot = example_robot_data.load("panda")
    return dp.Arm(robot.model, name="panda", q_home=robot.q0, visual_model=robot.visual_model)


@pytest.fixture(scope="module")
def panda_arm() -> dp.Arm:
    """Panda with its two fingers locked at home: the 7-joint arm."""
    return load_arm("panda", lock=PANDA_FINGERS)


@pytest.fixture
def mesh_robot(tmp_path) -> tuple[Path, Path, Path, Path]:
    """A URDF in robot/ with one mesh by relative path, one by package://mypkg/...;
    the package lives in an unrelated folder. Returns (urdf, pkg_root, rel_mesh, pkg_mesh)."""
    robot, pkg_root = tmp_path / "robot", tmp_path / "elsewhere"
    (robot / "meshes").mkdir(parents=True)
    (pkg_root / "mypkg" / "meshes").mkdir(parents=True)
    rel_mesh = robot / "meshes" / "link.stl"
    pkg_mesh = pkg_root / "mypkg" / "meshes" / "cover.stl"
    rel_mesh.write_text(TETRAHEDRON_STL)
    pkg_mesh.write_text(TETRAHEDRON_STL)
    visuals = (
        '<visual><geometry><mesh filename="meshes/link.stl"/></geometry></visual>'
        '<visual><geometry><mesh filename="package://mypkg/meshes/cover.stl"/></geometry></visual>'
    )
    links = {"base": "", "l1": INERTIAL + visuals}
    text = urdf_text(links, [revolute("j1", "base", "l1")], "meshy")
    path = robot / "meshy.urdf"
    path.write_text(text)
    return path, pkg_root, rel_mesh, pkg_mesh


def random_configurations(arm: dp.Arm, rng, n: int = 5):
    for _ in range(n):
        yield pin.randomConfiguration(arm.model, -np.ones(arm.nq), np.ones(arm.nq))


# --- Sources -------------------------------------------------------------------------------


def test_load_from_file_path_str_and_pathlike(rng):
    path = builtin_urdf("two_link_planar")
    by_str, by_path = load_arm(str(path)), load_arm(path)
    reference = dp.load_builtin("two_link_planar")
    for arm in (by_str, by_path):
        assert (arm.nq, arm.nv) == (2, 2)
        assert arm.name == "two_link_planar"  # the file's stem
        assert arm.urdf == str(path)
        assert arm.joint_names == ["joint1", "joint2"]
    for q in rng.uniform(-np.pi, np.pi, (5, 2)):
        np.testing.assert_allclose(by_path.mass_matrix(q), reference.mass_matrix(q), atol=1e-12)


def test_load_from_urdf_string_is_the_file(rng):
    path = builtin_urdf("two_link_planar")
    from_file = load_arm(path)
    from_string = load_arm(path.read_text())
    assert from_string.name == "urdf_string"
    assert from_string.urdf is None
    assert from_string.joint_names == from_file.joint_names
    for q in rng.uniform(-np.pi, np.pi, (5, 2)):
        np.testing.assert_allclose(from_string.mass_matrix(q), from_file.mass_matrix(q), atol=1e-12)
        g_file = pin.computeGeneralizedGravity(from_file.model, from_file.data, q)
        g_str = pin.computeGeneralizedGravity(from_string.model, from_string.data, q)
        np.testing.assert_allclose(g_str, g_file, atol=1e-12)


def test_load_from_string_with_leading_whitespace_and_name():
    arm = load_arm("\n   " + TWO_LINK_STRING, name="mine")
    assert arm.name == "mine"
    assert arm.joint_names == ["j1", "j2"]


@pytest.mark.parametrize("name, nv", [("two_link_planar", 2), ("single_link", 1)])
def test_load_shipped_name(name, nv):
    arm = load_arm(name)
    assert arm.name == name
    assert arm.nv == nv
    assert arm.urdf == str(builtin_urdf(name))


def test_load_ur5(ur5):
    robot = example_robot_data.load("ur5")
    assert ur5.name == "ur5"
    assert (ur5.nq, ur5.nv) == (6, 6)
    assert ur5.joint_names[0] == "shoulder_pan_joint"
    assert ur5.joint_names[-1] == "wrist_3_joint"
    np.testing.assert_allclose(ur5.q_home, robot.q0)
    M = pin.crba(robot.model, robot.data, robot.q0)
    np.testing.assert_allclose(ur5.mass_matrix(robot.q0), np.triu(M) + np.triu(M, 1).T, atol=1e-12)


def test_load_panda():
    panda = load_arm("panda", lock=["panda_finger_joint2"], unlock=True)  # one finger free
    assert panda.name == "panda"
    assert (panda.nq, panda.nv) == (8, 8)
    assert PANDA_FINGERS[0] in panda.joint_names and PANDA_FINGERS[1] not in panda.joint_names
    # The home configuration is example-robot-data's q0 (the SRDF's), not the neutral one.
    np.testing.assert_allclose(panda.q_home, example_robot_data.load("panda").q0[:8])


def test_erd_arm_mass_matrix_is_positive_definite(ur5, panda_arm, rng):
    for arm in (ur5, panda_arm):
        for q in random_configurations(arm, rng):
            assert np.linalg.eigvalsh(arm.mass_matrix(q)).min() > 0
            np.testing.assert_allclose(
                arm.mass_matrix(q) @ arm.minverse(q), np.eye(arm.nv), atol=1e-8
            )


# --- Meshes --------------------------------------------------------------------------------


def test_relative_and_package_mesh_paths_resolved(mesh_robot):
    path, pkg_root, rel_mesh, pkg_mesh = mesh_robot
    arm = load_arm(path, package_dirs=[pkg_root])
    assert arm.package_dirs == (str(pkg_root),)
    geoms = arm.visual_model.geometryObjects
    assert len(geoms) == 2
    paths = [Path(g.meshPath) for g in geoms]
    assert all(p.is_file() for p in paths)
    assert {p.resolve() for p in paths} == {rel_mesh.resolve(), pkg_mesh.resolve()}
    # Each visual hangs on the joint that moves link l1.
    assert {g.parentJoint for g in geoms} == {arm.model.getJointId("j1")}


def test_package_dir_as_str(mesh_robot):
    path, pkg_root, _, pkg_mesh = mesh_robot
    arm = load_arm(str(path), package_dirs=(str(pkg_root),))
    paths = {Path(g.meshPath).resolve() for g in arm.visual_model.geometryObjects}
    assert pkg_mesh.resolve() in paths


def test_missing_package_still_loads_dynamics(mesh_robot):
    """Without the package folder its mesh cannot be found: the dynamics still load, the
    other mesh too, and a warning names the missing one (tests/test_meshes.py)."""
    path, _, rel_mesh, _ = mesh_robot
    with pytest.warns(UserWarning, match="package://mypkg/meshes/cover.stl"):
        arm = load_arm(path)
    assert arm.nv == 1
    assert rel_mesh.resolve() in {Path(g.meshPath) for g in arm.visual_model.geometryObjects}
    assert arm.mass_matrix(arm.q_home)[0, 0] > 0


# --- Locked joints -------------------------------------------------------------------------


def test_locking_panda_fingers(panda, panda_arm):
    assert (panda_arm.nq, panda_arm.nv) == (7, 7)
    assert panda_arm.joint_names == panda.joint_names[:7]
    assert not set(PANDA_FINGERS) & set(panda_arm.joint_names)
    # The kept joints keep their home configuration.
    np.testing.assert_allclose(panda_arm.q_home, panda.q_home[:7])
    assert panda_arm.visual_model is not None
    assert panda_arm.visual_model.ngeoms == panda.visual_model.ngeoms


def test_locked_fingers_ride_along_as_rigid_mass(panda, panda_arm, rng):
    """With the fingers fixed at home, the reduced M(q) is the full M's 7 x 7 arm block and
    the reduced gravity torque is the full one's on the arm joints."""
    fingers = panda.q_home[7:]
    for q7 in random_configurations(panda_arm, rng):
        q9 = np.concatenate((q7, fingers))
        np.testing.assert_allclose(
            panda_arm.mass_matrix(q7), panda.mass_matrix(q9)[:7, :7], atol=1e-10
        )
        g7 = pin.computeGeneralizedGravity(panda_arm.model, panda_arm.data, q7)
        g9 = pin.computeGeneralizedGravity(panda.model, panda.data, q9)
        np.testing.assert_allclose(g7, g9[:7], atol=1e-10)


def test_lock_a_middle_joint_keeps_home_of_the_others(ur5):
    q_home = np.array([0.1, -0.2, 0.3, -0.4, 0.5, -0.6])
    arm = load_arm("ur5", lock=["elbow_joint"], q_home=q_home)
    assert arm.nv == 5
    assert "elbow_joint" not in arm.joint_names
    np.testing.assert_allclose(arm.q_home, np.delete(q_home, 2))


def test_unknown_lock_joint_raises():
    with pytest.raises(JointNotFound) as info:
        load_arm("two_link_planar", lock=["joint1", "elbw"])
    err = info.value
    assert err.name == "elbw"
    assert err.valid == ["joint1", "joint2"]
    assert "elbw" in str(err) and "joint1" in str(err)
    assert isinstance(err, KeyError) and isinstance(err, dp.DobacError)


# --- Floating base -------------------------------------------------------------------------


def test_floating_base_erd_model_raises_with_advice():
    with pytest.raises(FloatingBaseError) as info:
        load_arm("solo8")
    err = info.value
    assert isinstance(err, ModelError)
    assert err.joint == "root_joint"
    message = str(err)
    assert "floating base" in message
    assert "lock" in message and "root_joint" in message  # says how to proceed


def test_locking_the_root_joint_fixes_the_base():
    arm = load_arm("solo8", lock=["root_joint"])
    assert arm.nq == arm.nv == 8
    assert "root_joint" not in arm.joint_names
    assert np.linalg.eigvalsh(arm.mass_matrix(arm.q_home)).min() > 0


def test_floating_base_model_refused_by_arm():
    model = pin.buildModelFromXML(TWO_LINK_STRING, pin.JointModelFreeFlyer())
    with pytest.raises(FloatingBaseError, match="root_joint"):
        dp.Arm(model, name="flyer")


# --- Models that cannot be used ------------------------------------------------------------


@pytest.mark.parametrize(
    "text",
    ['<robot name="x"><link', '<robot name="x"></robot>', "<not_a_robot/>"],
    ids=["truncated", "no_links", "not_urdf"],
)
def test_malformed_urdf_string_raises(text):
    with pytest.raises(ModelError, match="URDF string is malformed"):
        load_arm(text)


def test_malformed_urdf_file_raises(tmp_path):
    path = tmp_path / "broken.urdf"
    path.write_text('<robot name="x"><link name="a"><joint')
    with pytest.raises(ModelError, match="not a valid URDF") as info:
        load_arm(path)
    assert str(path) in str(info.value)


def test_missing_urdf_file_raises(tmp_path):
    with pytest.raises(ModelError, match="no URDF file"):
        load_arm(tmp_path / "nowhere.urdf")


def test_massless_moving_link_raises():
    with pytest.raises(ModelError, match="singular mass matrix") as info:
        load_arm(MASSLESS_STRING)
    assert "'j2'" in str(info.value)  # names the joint that carries no inertia


def test_check_mass_matrix_accepts_a_good_arm_and_refuses_a_massless_one():
    check_mass_matrix(load_arm(TWO_LINK_STRING))
    massless = dp.Arm(pin.buildModelFromXML(MASSLESS_STRING), name="massless")
    with pytest.raises(ModelError, match="massless|singular"):
        check_mass_matrix(massless)


def test_no_moving_joint_raises():
    with pytest.raises(ModelError, match="no moving joint"):
        load_arm(urdf_text({"base": INERTIAL}, []))


def test_wrong_q_home_shape_raises():
    with pytest.raises(ModelError, match="q_home"):
        load_arm("two_link_planar", q_home=np.zeros(3))


def test_unknown_tool_frame_raises():
    with pytest.raises(dp.FrameNotFound, match="tool"):
        load_arm("two_link_planar", tool_frame="tol")


@pytest.mark.parametrize(
    "typo, expected", [("pandaa", "panda"), ("ur55", "ur5"), ("tiagoo", "tiago")]
)
def test_unknown_robot_suggests_close_matches(typo, expected):
    with pytest.raises(RobotNotFound) as info:
        load_arm(typo)
    err = info.value
    assert err.name == typo
    assert expected in err.valid
    assert "did you mean" in str(err) and expected in str(err).split("did you mean")[1]
    assert "two_link_planar" in err.valid  # the shipped arms are valid names too


def test_unknown_robot_without_close_match():
    with pytest.raises(RobotNotFound) as info:
        load_arm("qqqqqqqqqqqqqq")
    assert "did you mean" not in str(info.value)


# --- Continuous joints ---------------------------------------------------------------------


def test_continuous_joints():
    arm = load_arm("double_pendulum_continuous")
    assert (arm.nq, arm.nv) == (4, 2)
    lo, hi = arm.position_limits()
    assert np.all(np.isinf(lo)) and np.all(np.isinf(hi))
    # Each joint is a (cos, sin) pair on the unit circle.
    np.testing.assert_allclose(np.hypot(arm.q_home[0::2], arm.q_home[1::2]), 1.0)
    # pin.integrate / pin.difference, not angle arithmetic on the pair.
    s = np.array([3.0, -2.5])
    q = arm.configuration(s)
    np.testing.assert_allclose(np.hypot(q[0::2], q[1::2]), 1.0)
    np.testing.assert_allclose(arm.coordinates(q), s, atol=1e-12)


def test_robot_list_is_cached_per_version(tmp_path, monkeypatch):
    """The list is read back from the cache; a damaged cache is not trusted."""
    import json

    from dobac_pin.model import catalog as robots

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    cache = robots._cache_file()
    assert cache.parent == tmp_path / "dobac-pin" and "erd" in cache.name and "pin" in cache.name
    cache.parent.mkdir(parents=True)
    fake = [{"name": "ur5", "kind": "arm", "why": "6-joint chain", "joints": 6, "nq": 6, "nv": 6}]
    cache.write_text(json.dumps(fake))
    assert robots.list_fixed_base_arms() == fake
    cache.write_text("{not json")
    monkeypatch.setattr(robots, "fixed_base_candidates", lambda: ["ur5", "solo8"])
    assert robots.list_fixed_base_arms() == fake  # rebuilt: solo8 floats, so not listed
    assert json.loads(cache.read_text()) == fake
