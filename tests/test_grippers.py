"""Grippers locked by default: finger joints found by name, mimic tag or a prismatic pair."""

from __future__ import annotations

import pytest

import dobac_pin as dp
from dobac_pin.cli import main
from dobac_pin.model.grippers import gripper_joints
from dobac_pin.model.validate import MimicJointError

PANDA_FINGERS = ("panda_finger_joint1", "panda_finger_joint2")


def test_z1_gripper_is_locked_unless_unlocked():
    arm = dp.load_arm("z1")
    assert arm.locked_grippers == ("jointGripper",) and arm.nv == 6
    assert "jointGripper" not in arm.joint_names
    assert dp.load_arm("z1", unlock=True).nv == 7


def test_panda_fingers_are_locked_and_its_mimic_refused_when_unlocked():
    arm = dp.load_arm("panda")
    assert arm.locked_grippers == PANDA_FINGERS and arm.nv == 7
    with pytest.raises(MimicJointError):
        dp.load_arm("panda", unlock=True)
    # a finger the user locks is not said twice
    assert dp.load_arm("panda", lock=PANDA_FINGERS[:1]).locked_grippers == PANDA_FINGERS[1:]


def test_so101_gripper_is_locked():
    arm = dp.load_arm("so101", lock=("root_joint",))  # its loader adds a floating base
    assert arm.locked_grippers == ("gripper",) and arm.nv == 5


def test_an_arm_without_gripper_keeps_every_joint():
    for name in ("ur5", "two_link_planar"):
        assert dp.load_arm(name).locked_grippers == ()


LINK = '<link name="{n}"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>'  # noqa: E501


def _urdf(joints: str, links: list[str]) -> str:
    return f'<robot name="r">{"".join(LINK.format(n=n) for n in links)}{joints}</robot>'


def test_an_unnamed_prismatic_pair_at_the_chain_end_is_a_gripper():
    joints = (
        '<joint name="shoulder" type="revolute"><parent link="base"/><child link="arm"/>'
        '<axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="5"/></joint>'
    )
    for side in ("left", "right"):
        joints += (
            f'<joint name="{side}" type="prismatic"><parent link="arm"/><child link="{side}_pad"/>'
            '<axis xyz="0 1 0"/><limit lower="0" upper="0.04" effort="10" velocity="1"/></joint>'
        )
    xml = _urdf(joints, ["base", "arm", "left_pad", "right_pad"])
    arm = dp.load_arm(xml, name="r")
    assert arm.locked_grippers == ("left", "right") and arm.joint_names == ["shoulder"]
    # one prismatic joint at the end is an arm's linear axis, not a finger
    one = _urdf(joints.rsplit("<joint", 1)[0], ["base", "arm", "left_pad"])
    assert gripper_joints(dp.load_arm(one, name="r", unlock=True).model, one) == []


def test_the_command_line_says_which_joints_it_locked(tmp_path, capsys):
    args = ["simulate", "--robot", "z1", "--duration", "0.05", "--controllers", "pd"]
    assert main([*args, "--out", str(tmp_path / "a"), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert err.count("locked the gripper joints jointGripper") == 1 and "--unlock" in err
    assert main([*args, "--unlock", "--out", str(tmp_path / "b"), "--quiet"]) == 0
    assert "locked the gripper" not in capsys.readouterr().err
