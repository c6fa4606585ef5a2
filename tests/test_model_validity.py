"""A malformed model is refused by name, never simulated as another model (issue 12, class 4).

Each malformation is written into a valid two-joint chain (tests/chains.py) and must be
refused with a ModelError naming the link or joint and the value, from a URDF string, a
file and on the command line (exit status 2, one line); a <mimic> joint must be locked;
the shipped arms and example-robot-data's fixed-base arms load as before.
"""

from __future__ import annotations

import math

import example_robot_data
import numpy as np
import pinocchio as pin
import pytest
from chains import chain_urdf
from test_cli import assert_one_line_error, run_cli

import dobac_pin as dp
from dobac_pin.exceptions import ModelError
from dobac_pin.model import load_arm
from dobac_pin.model.loader import builtin_urdf
from dobac_pin.model.validate import MimicJointError, check_model, check_urdf

VALID = chain_urdf(2, name="chain2")
MASS = '<mass value="0.1"/>'
AXIS = '<axis xyz="0 1 0"/>'  # joint0's
LIMIT = 'lower="-2.5" upper="2.5"'
ORIGIN = '<origin xyz="0 0 -0.05"/>'  # joint1's (joint0's is at the base)
INERTIAL_ORIGIN = '<origin xyz="0 0 -0.025"/>'


def broken(old: str, new: str) -> str:
    """VALID with the first occurrence of old (in link0 or joint0) replaced by new."""
    assert old in VALID
    return VALID.replace(old, new, 1)


# (name, URDF, what the message must name)
CASES = [
    ("mass nan", broken(MASS, '<mass value="nan"/>'), ("link 'link0'", 'value="nan"', "massless")),
    ("mass inf", broken(MASS, '<mass value="inf"/>'), ("link 'link0'", 'value="inf"')),
    (
        "mass negative",
        broken(MASS, '<mass value="-0.1"/>'),
        ("link 'link0'", 'value="-0.1"', ">= 0"),
    ),
    ("mass not a number", broken(MASS, '<mass value="heavy"/>'), ("link 'link0'", "heavy")),
    ("inertia nan", broken('ixx="', 'ixx="nan" ixx_="'), ("link 'link0'", 'ixx="nan"')),
    (
        "inertia negative moment",
        broken('ixx="', 'ixx="-1" ixx_="'),
        ("link 'link0'", "not positive semi-definite", "-1"),
    ),
    ("inertia indefinite", broken('ixy="0"', 'ixy="0.01"'), ("link 'link0'", "principal moments")),
    (
        "inertial origin nan",
        broken(INERTIAL_ORIGIN, '<origin xyz="0 0 nan"/>'),
        ("link 'link0'", "inertial", 'xyz="0 0 nan"'),
    ),
    (
        "joint origin nan",
        broken(ORIGIN, '<origin xyz="nan 0 -0.05"/>'),
        ("joint 'joint1'", 'xyz="nan 0 -0.05"'),
    ),
    (
        "joint rpy inf",
        broken(ORIGIN, '<origin xyz="0 0 -0.05" rpy="0 inf 0"/>'),
        ("joint 'joint1'", 'rpy="0 inf 0"'),
    ),
    ("axis zero", broken(AXIS, '<axis xyz="0 0 0"/>'), ("joint 'joint0'", "zero length")),
    ("axis nan", broken(AXIS, '<axis xyz="0 nan 0"/>'), ("joint 'joint0'", 'xyz="0 nan 0"')),
    (
        "lower > upper",
        broken(LIMIT, 'lower="2.5" upper="-2.5"'),
        ("joint 'joint0'", "lower > upper", "lower=2.5", "upper=-2.5"),
    ),
    ("lower nan", broken(LIMIT, 'lower="nan" upper="2.5"'), ("joint 'joint0'", 'lower="nan"')),
    (
        "effort negative",
        broken('effort="', 'effort="-1" effort_="'),
        ("joint 'joint0'", "negative effort", 'effort="-1"'),
    ),
    ("inertial without mass", broken(MASS, ""), ("urdfdom dropped", "must have a mass")),
    (
        "inertia attribute missing",
        broken("<inertia ixx=", "<inertia ixxx="),
        ("urdfdom dropped", "ixx"),
    ),
    (
        "velocity negative",
        broken('velocity="10"', 'velocity="-10"'),
        ("joint 'joint0'", "negative velocity", 'velocity="-10"'),
    ),
]
IDS = [c[0] for c in CASES]


@pytest.mark.parametrize("name, urdf, fragments", CASES, ids=IDS)
def test_malformed_urdf_string_is_refused_by_name(name, urdf, fragments):
    with pytest.raises(ModelError) as info:
        load_arm(urdf)
    message = str(info.value)
    assert message.startswith("chain2: ") and message.count("\n") == 0
    for fragment in fragments:
        assert fragment in message, (fragment, message)


@pytest.mark.parametrize("name, urdf, fragments", CASES[::3], ids=IDS[::3])
def test_malformed_urdf_file_is_refused(tmp_path, name, urdf, fragments):
    path = tmp_path / "arm.urdf"
    path.write_text(urdf)
    with pytest.raises(ModelError, match=fragments[0]):
        load_arm(path)


@pytest.mark.parametrize("name, urdf, fragments", CASES[1::4], ids=IDS[1::4])
def test_malformed_urdf_on_the_command_line(tmp_path, capsys, name, urdf, fragments):
    path = tmp_path / "arm.urdf"
    path.write_text(urdf)
    out = tmp_path / "out"
    code, _, err = run_cli(
        [
            "simulate",
            "--robot",
            str(path),
            "--duration",
            "0.01",
            "--controllers",
            "pd",
            "--quiet",
            "--out",
            str(out),
        ],
        capsys,
    )
    assert_one_line_error(code, err, *fragments)
    assert not out.exists()  # nothing written


def test_every_problem_is_counted():
    urdf = broken(MASS, '<mass value="nan"/>').replace(LIMIT, 'lower="1" upper="0"')
    with pytest.raises(ModelError, match=r"link 'link0'.*\(and 2 more problems\)"):
        load_arm(urdf)  # the mass, joint0's and joint1's limits


def test_equal_limits_and_zero_effort_are_accepted():
    """lower == upper (urdfdom's default when a limit is omitted) and effort 0 (no limit)."""
    urdf = VALID.replace(LIMIT, 'lower="0" upper="0"').replace('effort="', 'effort="0" e="')
    arm = load_arm(urdf)
    assert arm.nv == 2


def test_indefinite_inertia_of_a_link_welded_to_the_base_is_accepted():
    """It never enters M (Tiago's antennas have one); on a moving link it is refused."""
    welded = (
        '<link name="antenna"><inertial><mass value="0.01"/><inertia ixx="-1e-8" '
        'iyy="1e-8" izz="1e-8" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        '<joint name="antenna_joint" type="fixed"><parent link="base"/>'
        '<child link="antenna"/></joint></robot>'
    )
    assert load_arm(VALID.replace("</robot>", welded)).nv == 2
    moving = welded.replace('parent link="base"', 'parent link="link1"')
    with pytest.raises(ModelError, match="link 'antenna'.*not positive semi-definite"):
        load_arm(VALID.replace("</robot>", moving))


def test_the_valid_chain_loads_with_its_masses():
    arm = load_arm(VALID)
    masses = [arm.model.inertias[j].mass for j in range(1, arm.model.njoints)]
    np.testing.assert_allclose(masses, [0.1, 0.1])


# --- mimic joints: refused unless locked ---------------------------------------------------

MIMIC = VALID.replace(
    '<joint name="joint1" type="revolute">',
    '<joint name="joint1" type="revolute"><mimic joint="joint0" multiplier="-1"/>',
)


def test_mimic_joint_is_refused_with_the_lock_to_use():
    assert load_arm(MIMIC).locked_grippers == ("joint1",)  # a coupled finger: locked
    with pytest.raises(MimicJointError) as info:
        load_arm(MIMIC, unlock=True)
    message = str(info.value)
    assert "'joint1' mimics 'joint0'" in message
    assert "--lock joint1" in message and "lock=['joint1']" in message
    assert info.value.joints == [("joint1", "joint0")]


def test_locked_mimic_joint_loads_without_it():
    arm = load_arm(MIMIC, lock=["joint1"])
    assert arm.joint_names == ["joint0"]


def test_mimic_joint_on_the_command_line(tmp_path, capsys):
    path = tmp_path / "mimic.urdf"
    path.write_text(MIMIC)
    code, _, err = run_cli(
        [
            "simulate",
            "--robot",
            str(path),
            "--duration",
            "0.01",
            "--controllers",
            "pd",
            "--quiet",
            "--unlock",
            "--out",
            str(tmp_path / "o"),
        ],
        capsys,
    )
    assert_one_line_error(code, err, "mimics 'joint0'", "--lock joint1")


def test_mimic_error_survives_pickling():
    import pickle

    exc = pickle.loads(pickle.dumps(MimicJointError("arm", [("b", "a")])))
    assert exc.joints == [("b", "a")] and "--lock b" in str(exc)


def test_panda_fingers_mimic_is_refused_unless_locked():
    with pytest.raises(MimicJointError, match="'panda_finger_joint2' mimics 'panda_finger_joint1'"):
        load_arm("panda", unlock=True)
    assert load_arm("panda", lock=["panda_finger_joint2"], unlock=True).nv == 8


# --- checks on the built pin.Model ---------------------------------------------------------


def valid_model() -> pin.Model:
    return pin.buildModelFromXML(VALID)


def test_check_model_accepts_the_valid_chain():
    check_model(valid_model(), "chain2")


@pytest.mark.parametrize(
    "what",
    [
        "mass nan",
        "mass negative",
        "lever nan",
        "rotational inertia",
        "placement",
        "limits crossed",
        "effort negative",
    ],
)
def test_check_model_refuses_a_broken_model(what):
    model = valid_model()
    if what == "mass nan":
        model.inertias[1] = pin.Inertia(math.nan, np.zeros(3), np.eye(3) * 1e-4)
    elif what == "mass negative":
        model.inertias[1] = pin.Inertia(-1.0, np.zeros(3), np.eye(3) * 1e-4)
    elif what == "lever nan":
        model.inertias[1] = pin.Inertia(0.1, np.array([0.0, math.nan, 0.0]), np.eye(3) * 1e-4)
    elif what == "rotational inertia":
        inertia = pin.Inertia(0.1, np.zeros(3), np.eye(3) * 1e-4)
        inertia.inertia = np.diag([-1.0, 1e-4, 1e-4])  # the constructor refuses it
        model.inertias[1] = inertia
    elif what == "placement":
        model.jointPlacements[2] = pin.SE3(np.eye(3), np.array([0.0, 0.0, math.inf]))
    elif what == "limits crossed":
        model.lowerPositionLimit = np.array([1.0, -1.0])
        model.upperPositionLimit = np.array([0.0, 1.0])
    elif what == "effort negative":
        model.effortLimit = np.array([-1.0, 1.0])
    with pytest.raises(ModelError, match="chain2: .*joint 'joint[01]'"):
        check_model(model, "chain2")


def test_check_urdf_leaves_names_and_missing_files_to_the_loader(tmp_path):
    check_urdf("ur5")
    check_urdf(tmp_path / "nowhere.urdf")
    check_urdf("<robot name='x'><link")  # not XML: urdfdom says what is wrong


# --- what must still load ------------------------------------------------------------------

ACCEPTED = [
    ("two_link_planar", ()),
    ("single_link", ()),
    ("ur5", ()),
    ("ur3", ()),
    ("z1", ()),
    ("double_pendulum", ()),
    ("kinova", ()),
    ("talos_arm", ()),
    ("bravo7_no_ee", ()),
    ("tiago_no_hand", ()),  # an indefinite inertia on its base's antenna, which never moves
    ("panda", ("panda_finger_joint1", "panda_finger_joint2")),
]


@pytest.mark.parametrize("robot, lock", ACCEPTED, ids=[r for r, _ in ACCEPTED])
def test_shipped_and_example_robot_data_arms_still_load(robot, lock):
    arm = load_arm(robot, lock=lock)
    assert arm.nv >= 1
    assert np.all(np.isfinite(arm.mass_matrix(arm.q_home)))


def test_talos_arm_mimic_gripper_is_not_in_its_model():
    """example-robot-data's talos_arm URDF has mimic joints (the gripper's) that its
    loader does not build: only mimic joints in the model are refused."""
    robot = example_robot_data.load("talos_arm")
    text = open(robot.urdf).read()
    assert "<mimic" in text
    arm = dp.load_arm("talos_arm", unlock=True)  # its gripper joint kept
    assert arm.nv == robot.model.nv


def test_a_urdf_too_large_to_be_one_is_refused_before_parsing(tmp_path, monkeypatch, capsys):
    """A URDF padded to more than MAX_URDF_BYTES (a 200 MB file kept the loader busy for
    minutes): refused at once, from a file and as text, on the CLI in one line."""
    from dobac_pin.cli import main
    from dobac_pin.model import validate

    monkeypatch.setattr(validate, "MAX_URDF_BYTES", 4096)
    text = builtin_urdf("two_link_planar").read_text()
    padded = text.replace("</robot>", "<!--" + "x" * 8192 + "--></robot>")
    path = tmp_path / "padded.urdf"
    path.write_text(padded)
    for source in (path, padded):
        with pytest.raises(ModelError, match="MiB"):
            dp.load_arm(source)
    assert main(["simulate", "--robot", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "a URDF may have here" in err[0]
    assert not (tmp_path / "o").exists()
    dp.load_arm(builtin_urdf("two_link_planar"))  # a real one is far below
