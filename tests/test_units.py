"""A prismatic joint is reported in metres (N, m/s²) wherever a unit is shown: the printed
table, metrics.json and the figures' labels; a revolute joint in rad (N m, rad/s²)."""

from __future__ import annotations

import pytest
from figure_capture import Captured, simulate, slider_urdf, ylabels

import dobac_pin as dp
from dobac_pin.sim.metrics import joint_units


@pytest.fixture(scope="module")
def slider_run(tmp_path_factory):
    """simulate on the revolute-prismatic arm: (code, stdout, metrics, figures, folder)."""
    folder = tmp_path_factory.mktemp("units")
    with pytest.MonkeyPatch.context() as mp:
        figures = Captured.install(mp)
        code, out, _, metrics = simulate(
            slider_urdf(folder), folder / "out", "--duration", "1", "--controllers", "dobac,pd"
        )
    return code, out, metrics, figures, folder / "out"


def test_the_arm_has_a_revolute_and_a_prismatic_joint(tmp_path):
    arm = dp.load_arm(str(slider_urdf(tmp_path)))
    assert arm.joint_names == ["yaw", "slide"]
    assert joint_units(arm) == ["rad", "m"]


def test_table_prints_each_joint_with_its_unit(slider_run):
    code, out, *_ = slider_run
    assert code == 0
    assert "slide [m]" in out and "yaw [rad]" in out
    assert "slide [rad]" not in out


def test_metrics_json_gives_each_joint_its_unit(slider_run):
    metrics = slider_run[2]
    for run in metrics["runs"].values():
        assert run["joints"] == ["yaw", "slide"]
        assert run["units"]["Mz"] == ["rad", "m"]
        assert run["units"]["sigma"] == ["rad", "m"]
        assert run["units"]["tau_max"] == ["N m", "N"]


@pytest.mark.parametrize(
    ("figure", "labels"),
    [
        ("tracking.png", ["q − q_home [rad]", "z1 [rad]", "q − q_home [m]", "z1 [m]"]),
        ("errors.png", ["z1 [rad]", "z1 [m]"]),
        ("estimate.png", ["f + d [rad/s²]", "f + d [m/s²]"]),
        ("inputs.png", ["τ [N m]", "τ − τ_pd [N m]", "F [N]", "F − F_pd [N]"]),
    ],
)
def test_figure_labels_carry_each_joints_unit(slider_run, figure, labels):
    figures = slider_run[3]
    assert ylabels(figures[figure]) == labels


def test_the_result_file_keeps_the_units(slider_run):
    metrics, folder = slider_run[2], slider_run[4]
    result = dp.SimulationResult.load(folder / metrics["runs"]["pd"]["file"])
    assert result.meta["joint_units"] == ["rad", "m"]
