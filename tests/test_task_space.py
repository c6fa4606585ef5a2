"""dobac_pin.reference.TaskSpace: a frame's path through pink's differential IK."""

from __future__ import annotations

import argparse

import numpy as np
import pinocchio as pin
import pytest

import dobac_pin as dp
from dobac_pin.cli.reference_options import reference_from_flags
from dobac_pin.exceptions import ConfigError, PathTooFast, UnreachablePath
from dobac_pin.reference import TaskSpace
from dobac_pin.reference.paths import circle_path, csv_path, is_task_csv, ramped_phase
from dobac_pin.reference.task_space import frame_positions, home_position
from dobac_pin.studies import ReferenceSpec

UR5_BENT = (0.0, -1.2, 1.5, -1.9, -1.57, 0.0)  # [rad] away from UR5's stretched zero pose


@pytest.fixture(scope="module")
def ur5():
    return dp.load_arm("ur5", q_home=UR5_BENT)


@pytest.fixture(scope="module")
def ur5_circle(ur5):
    return TaskSpace.circle(ur5, 3.0, radius=0.1, plane="xy", period=2.0, ramp_time=0.5)


def test_ramped_phase_is_smooth_and_reaches_its_rate():
    omega, ramp, h = 2.0, 0.8, 1e-5
    t = np.array([0.0, 0.3, ramp, 1.5])
    rate = (ramped_phase(t + h, omega, ramp) - ramped_phase(t - h, omega, ramp)) / (2 * h)
    np.testing.assert_allclose(rate[[0, 3]], [0.0, omega], atol=1e-6)
    assert ramped_phase(np.array([0.0]), omega, ramp)[0] == 0.0
    # continuous at the ramp's end: 0.5 ramp of phase lost to the ramp
    np.testing.assert_allclose(ramped_phase(np.array([2.0]), omega, ramp), omega * (2.0 - 0.4))


def test_ik_reproduces_the_circle_by_forward_kinematics(ur5, ur5_circle):
    t = np.linspace(0.0, 3.0, 601) + 0.003  # off the IK's knots (every 10 ms)
    s, _, _ = ur5_circle.sample_many(t[t <= 3.0])
    Q = np.array([ur5.configuration(x) for x in s])
    drawn = frame_positions(ur5, Q)
    asked, _ = circle_path(home_position(ur5), 0.1, "xy", 2.0, 0.5)(t[t <= 3.0])
    assert np.abs(drawn - asked).max() < 1e-5  # [m]: the spline between IK knots
    assert ur5_circle.miss.max() < 1e-8  # [m] at the knots
    centre = home_position(ur5) - np.array([0.1, 0.0, 0.0])
    radius = np.hypot(*(drawn - centre)[:, :2].T)
    np.testing.assert_allclose(radius, 0.1, atol=1e-5)


def test_the_tool_keeps_its_home_rotation_on_a_six_joint_arm(ur5, ur5_circle):
    data = ur5.model.createData()
    fid = ur5.frame_id(ur5.tool_frame)
    pin.framesForwardKinematics(ur5.model, data, ur5.q_home)
    home = data.oMf[fid].rotation.copy()
    for s in ur5_circle.sample_many(np.array([0.7, 1.9, 2.8]))[0]:
        pin.framesForwardKinematics(ur5.model, data, ur5.configuration(s))
        assert np.linalg.norm(pin.log3(home.T @ data.oMf[fid].rotation)) < 1e-6


def test_velocities_match_finite_differences_and_the_path(ur5, ur5_circle):
    h = 1e-5
    t = np.array([0.21, 0.77, 1.43, 2.05, 2.66])
    s, sd, sdd = ur5_circle.sample_many(t)
    s_up, sd_up, _ = ur5_circle.sample_many(t + h)
    s_dn, sd_dn, _ = ur5_circle.sample_many(t - h)
    np.testing.assert_allclose(sd, (s_up - s_dn) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(sdd, (sd_up - sd_dn) / (2 * h), atol=1e-5)
    # the frame's velocity J(q) s' is the path's own (finite differences of the circle)
    path = circle_path(home_position(ur5), 0.1, "xy", 2.0, 0.5)
    velocity = (path(t + h)[0] - path(t - h)[0]) / (2 * h)
    data = ur5.model.createData()
    fid = ur5.frame_id(ur5.tool_frame)
    for k in range(len(t)):
        q = ur5.configuration(s[k])
        J = pin.computeFrameJacobian(ur5.model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(J[:3] @ sd[k], velocity[k], atol=2e-4)  # [m/s]


def test_a_redundant_arm_draws_the_circle_with_its_posture_resolved():
    panda = dp.load_arm("panda", lock=("panda_finger_joint1", "panda_finger_joint2"))
    ref = TaskSpace.circle(panda, 2.0, radius=0.05, plane="yz", period=2.0, ramp_time=0.5)
    assert panda.nv == 7 and ref.miss.max() < 1e-6
    s = ref.sample_many(np.linspace(0.0, 2.0, 201))[0]
    assert np.abs(s).max() < 0.5  # [rad] the posture task keeps the arm near home


def test_a_path_out_of_reach_is_refused_with_its_time_and_distance():
    arm = dp.load_builtin("two_link_planar")  # links of 1 m, home stretched along x
    with pytest.raises(UnreachablePath) as err:
        TaskSpace.line(arm, 4.0, length=0.3, axis="x", period=4.0, ramp_time=1.0)
    # farthest at theta = pi: 0.5 ramp + (t - 1) = 2 -> t = 2.5 s, 0.3 m beyond the reach
    assert err.value.time == pytest.approx(2.5, abs=0.011)
    assert err.value.distance == pytest.approx(0.3, abs=1e-6)
    assert err.value.frame == "tool" and "2.500 s" in str(err.value)


def test_a_path_past_a_joint_limit_is_refused_naming_the_joint():
    arm = dp.load_builtin("two_link_planar")  # joint1 in [-pi, pi]
    # a circle of radius 2 through home, centred on joint1: joint1 must turn past pi
    with pytest.raises(UnreachablePath) as err:
        TaskSpace.circle(arm, 5.0, radius=2.0, plane="xy", period=4.0, ramp_time=1.0)
    assert err.value.time > 2.4 and "joint1" in err.value.reason


def test_a_path_too_fast_for_the_joints_is_refused(ur5):
    with pytest.raises(PathTooFast) as err:
        TaskSpace.circle(ur5, 2.0, radius=0.1, period=0.3, ramp_time=0.2)
    assert err.value.speed > err.value.limit
    assert err.value.joint in ur5.joint_names


def _write(path, text):
    path.write_text(text)
    return path


def test_task_csv_is_told_from_a_joint_csv_by_its_header(tmp_path):
    task = _write(tmp_path / "p.csv", "# a path\nt, x, y, z\n0, 1, 2, 3\n1, 1, 2, 4\n")
    joints = _write(tmp_path / "q.csv", "0, 0.1, 0.2, 0.3\n1, 0.2, 0.1, 0.0\n")
    named = _write(tmp_path / "n.csv", "t,q1,q2,q3\n0,0,0,0\n1,1,1,1\n")
    assert is_task_csv(task) and not is_task_csv(joints) and not is_task_csv(named)
    path, t_end = csv_path(task)
    assert t_end == 1.0
    p, rotations = path(np.array([0.0, 0.5, 1.0, 2.0]))
    assert rotations is None
    np.testing.assert_allclose(p[[0, 2, 3]], [[1, 2, 3], [1, 2, 4], [1, 2, 4]])
    np.testing.assert_allclose(p[1], [1, 2, 3.5])  # clamped spline: symmetric midpoint


def test_task_csv_with_quaternions_and_its_errors(tmp_path):
    good = _write(
        tmp_path / "r.csv",
        "t,x,y,z,qw,qx,qy,qz\n0,0,0,0,1,0,0,0\n1,0,0,1,0.7071068,0,0,0.7071068\n",
    )
    path, _ = csv_path(good)
    _, rotations = path(np.array([1.0]))
    np.testing.assert_allclose(rotations[0], pin.utils.rpyToMatrix(0, 0, np.pi / 2), atol=1e-6)
    late = _write(tmp_path / "late.csv", "t,x,y,z\n0.5,0,0,0\n1,0,0,1\n")
    with pytest.raises(ConfigError, match="starts at t = 0.5"):
        csv_path(late)
    back = _write(tmp_path / "back.csv", "t,x,y,z\n0,0,0,0\n1,0,0,1\n1,0,0,2\n")
    with pytest.raises(ConfigError, match="increase strictly"):
        csv_path(back)
    short = _write(tmp_path / "short.csv", "t,x,y,z\n0,0,0,0,4\n1,0,0,1,5\n")
    with pytest.raises(ConfigError):
        csv_path(short)


def test_waypoints_from_a_csv_file_are_followed(tmp_path, ur5):
    p0 = home_position(ur5)
    rows = [(0.0, *p0), (1.0, *(p0 + [0.0, 0.05, 0.0])), (2.0, *(p0 + [0.0, 0.05, 0.05]))]
    file = tmp_path / "w.csv"
    file.write_text("t,x,y,z\n" + "".join(",".join(map(str, r)) + "\n" for r in rows))
    ref = ReferenceSpec("csv", {"file": str(file)}).build(ur5, 2.0)  # told by its header
    assert isinstance(ref, TaskSpace) and ref.t1 == 2.0
    end = frame_positions(ur5, [ur5.configuration(ref.sample(2.0).s)])[0]
    np.testing.assert_allclose(end, rows[-1][1:], atol=1e-8)
    with pytest.raises(ConfigError, match="ends at t = 2"):
        ReferenceSpec("waypoints", {"file": str(file)}).build(ur5, 3.0).sample_many(np.array([3.0]))


def _flags(**given):
    names = ("reference", "frame", "radius", "plane", "axis", "length", "period")
    return argparse.Namespace(**{n: given.get(n) for n in names})


def test_the_reference_flags(tmp_path):
    spec = reference_from_flags(_flags(reference="circle", radius=0.2, frame="tool0"), None)
    assert spec == ReferenceSpec("circle", {"radius": 0.2, "frame": "tool0"})
    with pytest.raises(ConfigError, match="did you mean circle") as err:
        reference_from_flags(_flags(reference="cirle"), None)
    assert "sine, minjerk, circle, line" in str(err.value)
    with pytest.raises(ConfigError, match="--radius"):
        reference_from_flags(_flags(reference="sine", radius=0.1), None)
    with pytest.raises(ConfigError, match="--period"):
        reference_from_flags(_flags(period=2.0), None)
    task = _write(tmp_path / "p.csv", "t,x,y,z\n0,0,0,0\n1,0,0,1\n")
    assert reference_from_flags(_flags(reference=str(task)), None).kind == "waypoints"


def test_an_unknown_frame_lists_the_frames(ur5):
    with pytest.raises(dp.exceptions.FrameNotFound, match="tool0"):
        ReferenceSpec("circle", {"frame": "tool1"}).build(ur5, 1.0)


def test_a_run_records_the_moved_frame_and_the_playback_draws_its_path(ur5):
    import json
    import re

    from dobac_pin.studies import defaults_for
    from dobac_pin.viz.playback import build_page

    frame = "wrist_3_link"  # not the tool frame: the path drawn is this one's
    reference = ReferenceSpec("circle", {"radius": 0.05, "frame": frame, "period": 2.0})
    spec = defaults_for(ur5).replace(duration=0.3, window=None, controllers=("pd",))
    result = dp.run(spec.replace(reference=reference), arm=ur5, progress=False).results["pd"]
    assert result.meta["reference_frame"] == frame
    page = build_page(result, ur5)
    meta = json.loads(re.search(r'<script id="dobac-playback"[^>]*>(.*?)</script>', page, re.S)[1])
    assert meta["tool_frame"] == frame and f"end-effector path ({frame})" in page
