"""The home pose (issue 13): --q-home, [arm] q_home, load_arm(q_home=...), ArmSource, and
a default inside the joint limits for URDFs whose zero is outside them."""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest

import dobac_pin as dp
from dobac_pin.cli import main
from dobac_pin.exceptions import ConfigError
from dobac_pin.studies.defaults import TorqueLimitWarning, defaults_for
from dobac_pin.studies.spec import ArmSource

# A 2-joint arm: joint a's zero is inside [-1, 1], joint b's is outside [0.5, 1.5].
URDF = """<robot name="offset_arm">
  <link name="base"/>
  <link name="l1"><inertial><mass value="1"/><origin xyz="0.2 0 0"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l2"><inertial><mass value="1"/><origin xyz="0.2 0 0"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="a" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="100" velocity="5"/></joint>
  <joint name="b" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 0 1"/>
    <limit lower="0.5" upper="1.5" effort="100" velocity="5"/></joint>
</robot>"""


@pytest.fixture
def urdf(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "offset_arm.urdf"
    path.write_text(URDF)
    return path


def test_default_home_is_inside_the_limits(urdf):
    arm = dp.load_arm(str(urdf))
    np.testing.assert_array_equal(arm.q_home, [0.0, 1.0])  # zero kept where it fits


def test_paper_arms_keep_their_home():
    for name, nv in (("two_link_planar", 2), ("single_link", 1)):
        np.testing.assert_array_equal(dp.load_arm(name).q_home, np.zeros(nv))


@pytest.mark.parametrize(
    "value, expected",
    [
        ("mid", [0.0, 1.0]),
        ([0.5, 0.7], [0.5, 0.7]),
        ((-1.0, 1.5), [-1.0, 1.5]),
        (np.array([0.1, 0.6]), [0.1, 0.6]),
    ],
)
def test_python_q_home(urdf, value, expected):
    np.testing.assert_allclose(dp.load_arm(str(urdf), q_home=value).q_home, expected)
    np.testing.assert_allclose(ArmSource(str(urdf), q_home=value).load().q_home, expected)


@pytest.mark.parametrize(
    "value, fragment",
    [
        ([0.0, 0.0], "outside its limits"),
        ([2.0, 1.0], "outside its limits"),
        ([0.0], "needs 2 values"),
        ([0.0, 1.0, 0.0], "needs 2 values"),
        ([math.nan, 1.0], "finite"),
        ([0.0, math.inf], "finite"),
        ("middle", "mid"),
        ([True, 1.0], "finite"),
        ([], "at least one"),
    ],
)
def test_bad_q_home_is_refused(urdf, value, fragment):
    with pytest.raises(ConfigError, match=fragment) as info:
        dp.load_arm(str(urdf), q_home=value)
    assert isinstance(info.value, dp.ModelError)  # a bad value, about the model


def test_continuous_joints_take_an_angle():
    arm = dp.load_arm("double_pendulum_continuous", q_home=[0.5, -2.0])
    np.testing.assert_allclose(arm.angles(arm.q_home), [0.5, -2.0])
    np.testing.assert_allclose(arm.q_home[:2], [math.cos(0.5), math.sin(0.5)])
    with pytest.raises(ConfigError, match="unit norm"):
        dp.load_arm("double_pendulum_continuous", q_home=[2.0, 0.0, 1.0, 0.0])


def test_q_home_of_the_arm_left_after_locking():
    lock = ["panda_finger_joint1", "panda_finger_joint2"]
    home = [0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0]
    arm = dp.load_arm("panda", lock=lock, q_home=home)
    np.testing.assert_allclose(arm.q_home, home)
    with pytest.raises(ConfigError, match="panda_joint4"):
        dp.load_arm("panda", lock=lock, q_home=[0.0] * 7)  # joint 4's zero is outside


def run(argv, capsys):
    code = main(argv)
    return (code, *capsys.readouterr())


def home_of(out_dir, name="pd"):
    return dp.SimulationResult.load(out_dir / f"{name}.npz").q_ref[0]


def test_cli_and_toml_q_home(urdf, tmp_path, capsys):
    base = [
        "simulate",
        "--robot",
        str(urdf),
        "--duration",
        "0.02",
        "--controllers",
        "pd",
        "--quiet",
        "--reference",
        "minjerk",
    ]
    assert run([*base, "--out", "flag", "--q-home", "0.3,0.8"], capsys)[0] == 0
    np.testing.assert_allclose(home_of(tmp_path / "flag"), [0.3, 0.8])
    (tmp_path / "h.toml").write_text("[arm]\nq_home = [-0.2, 1.2]\n")
    assert run([*base, "--out", "toml", "--config", "h.toml"], capsys)[0] == 0
    np.testing.assert_allclose(home_of(tmp_path / "toml"), [-0.2, 1.2])
    # the flag wins over the file
    assert run([*base, "--out", "both", "--config", "h.toml", "--q-home", "mid"], capsys)[0] == 0
    np.testing.assert_allclose(home_of(tmp_path / "both"), [0.0, 1.0])
    (tmp_path / "m.toml").write_text('[arm]\nq_home = "mid"\n')
    assert run([*base, "--out", "mid", "--config", "m.toml"], capsys)[0] == 0
    assert json.loads((tmp_path / "mid" / "metrics.json").read_text())["runs"]["pd"]


@pytest.mark.parametrize(
    "flags, fragment",
    [
        (["--q-home", "0,0"], "outside its limits"),
        (["--q-home", "0.1"], "needs 2 values"),
        (["--q-home", "a,b"], "--q-home"),
        (["--q-home", "nan,1"], "--q-home"),
        (["--q-home", ""], "--q-home"),
    ],
)
def test_cli_bad_q_home(urdf, capsys, flags, fragment):
    code, _, err = run(["simulate", "--robot", str(urdf), "--quiet", *flags], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and fragment in err


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("[arm]\nq_home = [0.0, 0.0]\n", "outside its limits"),
        ("[arm]\nq_home = 'zero'\n", "mid"),
        ("[arm]\nq_home = [0.0, '1']\n", "one number per joint"),
        ("[arm]\nq_home = [0.0, nan]\n", "finite"),
    ],
)
def test_toml_bad_q_home(urdf, tmp_path, capsys, text, fragment):
    (tmp_path / "h.toml").write_text(text)
    code, _, err = run(["simulate", "--robot", str(urdf), "--config", "h.toml", "--quiet"], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and fragment in err


def test_q_home_leaves_the_paper_study():
    """A shipped paper arm at another home pose is not the paper's study any more."""
    from dobac_pin.studies.defaults import spec_for

    source = ArmSource("two_link_planar", q_home=(0.3, 0.2))
    assert spec_for(source, source.load()).study is None
    with pytest.raises(ConfigError, match="home pose"):
        spec_for(source, source.load(), "paper_simulation")


def test_torque_warning_names_the_q_home_options():
    arm = dp.load_arm("ur5")
    arm.model.effortLimit[:] = 1e-3  # cannot hold anything
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        defaults_for(arm)
    text = " ".join(str(w.message) for w in caught if w.category is TorqueLimitWarning)
    assert "--q-home" in text and "[arm] q_home" in text
