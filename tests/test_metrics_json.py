"""metrics.json: each run names its joints, gives each per-joint field its unit and the
metric window's start and end; the warnings of the runs are recorded (and still reach
stderr), and report.html shows them, escaped."""

from __future__ import annotations

import json
import warnings

import pytest
from figure_capture import simulate, slider_urdf

import dobac_pin as dp
from dobac_pin.studies.runner import DivergenceWarning, SaturationWarning
from dobac_pin.viz.report import write_report

OLD_KEYS = (
    "controller",
    "Mz",
    "mu",
    "sigma",
    "tau_max",
    "estimate_rel_rms",
    "saturated_fraction",
    "file",
)


@pytest.fixture(scope="module")
def two_link_out(tmp_path_factory):
    return tmp_path_factory.mktemp("metrics") / "two_link"


@pytest.fixture(scope="module")
def two_link(two_link_out):
    return simulate("two_link_planar", two_link_out, "--duration", "1", "--controllers", "dobac,pd")


def test_runs_name_their_joints_units_and_window(two_link):
    code, _, _, metrics = two_link
    assert code == 0
    names = dp.load_builtin("two_link_planar").joint_names
    for run in metrics["runs"].values():
        assert set(OLD_KEYS) <= set(run)  # what readers used stays
        assert run["joints"] == names
        for key in ("Mz", "mu", "sigma"):
            assert run["units"][key] == ["rad", "rad"]
        assert run["units"]["tau_max"] == ["N m", "N m"]
        assert run["window"]["end_s"] == pytest.approx(metrics["duration_s"])
        assert run["window"]["end_s"] - run["window"]["start_s"] == pytest.approx(
            metrics["window_s"]
        )
    assert metrics["warnings"] == []


def test_the_engine_is_recorded_and_reported(two_link, two_link_out):
    """metrics.json and report.html say which engine and integrator ran the true plant
    (test_mujoco_plant.py checks a MuJoCo run's)."""
    import pinocchio

    _, _, _, metrics = two_link
    assert metrics["engine"] == {
        "name": "pinocchio",
        "integrator": "rk4",
        "version": pinocchio.__version__,
        "substeps": 1,
    }
    page = (two_link_out / "report.html").read_text()
    assert f"engine pinocchio {pinocchio.__version__}, integrator rk4" in page


def test_saturation_is_recorded_printed_and_reported(tmp_path):
    urdf = slider_urdf(tmp_path, effort=0.05)  # far below what the motion needs
    code, _, err, metrics = simulate(
        urdf, tmp_path / "out", "--duration", "0.5", "--controllers", "dobac,pd"
    )
    assert code == 0
    saturation = [w for w in metrics["warnings"] if w["category"] == "SaturationWarning"]
    assert [w["message"].split()[0] for w in saturation] == ["dobac", "pd"]
    assert all("saturated the torque" in w["message"] for w in saturation)
    for w in saturation:
        assert f"dobac-pin: warning: {w['message']}" in err
    page = (tmp_path / "out" / "report.html").read_text()
    assert "<h2>Warnings</h2>" in page and saturation[0]["message"] in page


def test_a_divergence_is_a_recorded_warning_and_reaches_the_caller():
    study = dp.paper_simulation().with_duration(0.5).replace(max_velocity=1e-3, controllers=("pd",))
    with pytest.warns(DivergenceWarning, match="pd: "):
        outcome = dp.run(study)
    assert "pd" in outcome.failed
    assert [w["category"] for w in outcome.warnings] == ["DivergenceWarning"]
    assert outcome.warnings[0]["message"] == f"pd: {outcome.failed['pd']}"


def test_warnings_of_a_run_are_re_emitted_under_the_callers_filters(tmp_path):
    arm = dp.load_arm(str(slider_urdf(tmp_path, effort=0.05)))
    spec = dp.defaults_for(arm).with_duration(0.3).replace(controllers=("pd",))
    with warnings.catch_warnings():
        warnings.simplefilter("error", SaturationWarning)
        with pytest.raises(SaturationWarning, match="pd saturated"):
            dp.run(spec, arm=arm)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        outcome = dp.run(spec, arm=arm)
    assert [w["category"] for w in outcome.warnings] == ["SaturationWarning"]


def test_the_report_escapes_warning_messages(tmp_path):
    warning = {"category": "UserWarning", "message": "<script>x</script> & y"}
    metrics = {"robot": "arm", "runs": {}, "warnings": [warning]}
    (tmp_path / "metrics.json").write_text(json.dumps(metrics))
    page = write_report(tmp_path).read_text()
    assert "&lt;script&gt;x&lt;/script&gt; &amp; y" in page
    assert "<script>" not in page


def test_a_warning_before_the_runs_is_recorded_too(tmp_path):
    csv = tmp_path / "far.csv"
    csv.write_text("t, yaw, slide\n0, 0, 0\n0.5, 0.1, 0.5\n")  # slide's range is +-0.2 m
    code, _, err, metrics = simulate(
        slider_urdf(tmp_path),
        tmp_path / "out",
        "--duration",
        "0.5",
        "--controllers",
        "pd",
        "--reference",
        str(csv),
    )
    assert code == 0
    limits = [w for w in metrics["warnings"] if w["category"] == "ReferenceLimitWarning"]
    assert len(limits) == 1 and "'slide'" in limits[0]["message"]
    assert f"dobac-pin: warning: {limits[0]['message']}" in err
