"""dobac_pin.cli: the `dobac-pin` command. A good run writes metrics.json and one .npz per
run; every bad input gives exit status 2 and one line on stderr, never a traceback."""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import dobac_pin as dp
from dobac_pin.cli import build_parser, main

EXE = Path(sys.executable).with_name("dobac-pin")
DOBAC_PIN = str(EXE) if EXE.is_file() else shutil.which("dobac-pin")

MALFORMED_URDF = '<robot name="broken"><link name="a"><joint'
BAD_TOML = "[gains.dobac]\nnosuch_gain = 1.0\n"
RUN_KEYS = ("controller", "Mz", "mu", "sigma", "tau_max", "saturated_fraction", "file")


def run_cli(argv: list[str], capsys) -> tuple[int, str, str]:
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def run_exe(argv: list[str], cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess:
    assert DOBAC_PIN, "the dobac-pin command is not installed"
    return subprocess.run(
        [DOBAC_PIN, *argv], cwd=cwd, capture_output=True, text=True, timeout=timeout
    )


def assert_one_line_error(code: int, err: str, *fragments: str) -> None:
    assert code == 2
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1, f"expected one line on stderr, got {len(lines)}:\n{err}"
    assert lines[0].startswith("dobac-pin: ")
    for fragment in fragments:
        assert fragment in lines[0]


@pytest.fixture
def workdir(tmp_path, monkeypatch) -> Path:
    """A scratch folder as the working directory, holding the bad input files."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "broken.urdf").write_text(MALFORMED_URDF)
    (tmp_path / "unknown_key.toml").write_text(BAD_TOML)
    (tmp_path / "invalid.toml").write_text("x = [\n")
    (tmp_path / "a_file").write_text("not a folder")
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "old.txt").write_text("earlier results")
    (tmp_path / "bad.csv").write_text("t, q1, q2\n0, 0, 0\n1, 1, oops\n")
    return tmp_path


def simulate(*extra: str, robot: str = "two_link_planar", out: str = "out_dir") -> list[str]:
    return ["simulate", "--robot", robot, "--quiet", "--out", out, *extra]


# --- Bad inputs, in-process ----------------------------------------------------------------

BAD_INPUTS = {
    "no_such_file": (simulate(robot="nowhere/arm.urdf"), ["nowhere/arm.urdf"]),
    "unknown_robot": (simulate(robot="ur55"), ["ur55", "did you mean", "ur5"]),
    "malformed_urdf": (simulate(robot="broken.urdf"), ["broken.urdf", "not a valid URDF"]),
    "floating_base": (simulate(robot="solo8"), ["floating base", "--lock root_joint"]),
    "negative_duration": (simulate("--duration", "-1"), ["--duration", "> 0"]),
    "text_duration": (simulate("--duration", "abc"), ["--duration", "'abc'"]),
    "infinite_duration": (simulate("--duration", "inf"), ["--duration"]),
    "zero_dt": (simulate("--dt", "0"), ["--dt", "> 0"]),
    "zero_window": (simulate("--window", "0"), ["--window"]),
    "payload_format": (simulate("--payload", "badformat"), ["--payload", "KG@FRAME"]),
    "payload_mass": (simulate("--payload", "heavy@tool"), ["--payload", "KG@FRAME"]),
    "payload_negative": (simulate("--payload", "-1@tool"), ["--payload"]),
    "payload_frame": (simulate("--payload", "1@nosuchframe"), ["nosuchframe", "tool"]),
    "unknown_controller": (simulate("--controllers", "dobac,foo"), ["foo", "pd"]),
    "unknown_lock": (simulate("--lock", "nosuchjoint"), ["nosuchjoint", "joint1"]),
    "window_longer_than_duration": (
        simulate("--duration", "1", "--window", "2"),
        ["window", "longer than the run"],
    ),
    "config_unknown_key": (simulate("--config", "unknown_key.toml"), ["gains.dobac.nosuch_gain"]),
    "config_invalid_toml": (simulate("--config", "invalid.toml"), ["not valid TOML"]),
    "config_missing": (simulate("--config", "none.toml"), ["none.toml", "no such file"]),
    "reference_missing_csv": (simulate("--reference", "none.csv"), ["none.csv"]),
    "reference_bad_csv": (simulate("--reference", "bad.csv"), ["bad.csv:3"]),
    "out_is_a_file": (simulate(out="a_file"), ["a_file", "is a file"]),
    "out_not_empty": (simulate(out="full"), ["full", "--force"]),
    "unknown_flag": (simulate("--bogus", "3"), ["--bogus"]),
    "missing_robot": (["simulate", "--quiet"], ["--robot"]),
    "unknown_command": (["simulte"], ["simulte"]),
}


@pytest.mark.parametrize("name", BAD_INPUTS)
def test_bad_input_exits_2_with_one_line(workdir, capsys, name):
    argv, fragments = BAD_INPUTS[name]
    code, _, err = run_cli(argv, capsys)
    assert_one_line_error(code, err, *fragments)


@pytest.mark.parametrize(
    "name",
    [
        "no_such_file",
        "unknown_robot",
        "unknown_controller",
        "window_longer_than_duration",
        "out_is_a_file",
    ],
)
def test_bad_input_writes_no_results(workdir, capsys, name):
    argv, _ = BAD_INPUTS[name]
    assert main(argv) == 2
    assert not (workdir / "out_dir").exists()
    assert not (workdir / "out").exists()
    assert (workdir / "full" / "old.txt").read_text() == "earlier results"


def test_csv_with_wrong_joint_count(workdir, capsys):
    (workdir / "three.csv").write_text("0, 0, 0, 0\n1, 1, 1, 1\n")
    code, _, err = run_cli(simulate("--reference", "three.csv"), capsys)
    assert_one_line_error(code, err, "three.csv", "3 joint columns")


def test_no_command_prints_help_and_exits_2(capsys):
    code, out, _ = run_cli([], capsys)
    assert code == 2
    assert "simulate" in out and "robots" in out


# --- Bad inputs, through the installed command (real exit status, real stderr) -------------


@pytest.mark.parametrize(
    "name",
    ["no_such_file", "floating_base", "text_duration", "config_unknown_key", "out_not_empty"],
)
def test_bad_input_through_the_command(workdir, name):
    argv, fragments = BAD_INPUTS[name]
    proc = run_exe(argv, workdir)
    assert_one_line_error(proc.returncode, proc.stderr, *fragments)
    assert proc.stdout == ""


def test_malformed_urdf_through_the_command(workdir):
    """The URDF parser's own C++ messages must not reach the terminal: one line only."""
    argv, fragments = BAD_INPUTS["malformed_urdf"]
    proc = run_exe(argv, workdir)
    assert_one_line_error(proc.returncode, proc.stderr, *fragments)


# --- A good run ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def good_run(tmp_path_factory):
    """`simulate --robot two_link_planar --duration 1 --controllers dobac,pd`: (code, out, dir)."""
    out_dir = tmp_path_factory.mktemp("cli") / "two_link"
    argv = simulate(
        "--duration", "1", "--controllers", "dobac,pd", "--record-every", "1", out=str(out_dir)
    )
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = main(argv)
    return code, stdout.getvalue(), stderr.getvalue(), out_dir


def test_good_run_succeeds(good_run):
    code, out, err, out_dir = good_run
    assert code == 0
    assert "Traceback" not in err
    assert sorted(p.name for p in out_dir.iterdir()) == [
        "dobac.npz",
        "errors.png",
        "estimate.png",
        "inputs.png",
        "learning.png",
        "metrics.json",
        "pd.npz",
        "report.html",
        "tracking.png",
    ]
    assert "wrote" in out and "metrics.json" in out


def test_metrics_json_format(good_run):
    *_, out_dir = good_run
    metrics = json.loads((out_dir / "metrics.json").read_text())
    assert metrics["robot"] == "two_link_planar"
    assert metrics["window_s"] == pytest.approx(0.5)  # the second half of the run
    assert list(metrics["runs"]) == ["dobac", "pd"]
    for name, run in metrics["runs"].items():
        assert set(RUN_KEYS) <= set(run)
        assert run["controller"] == name
        assert run["file"] == f"{name}.npz"
        for key in ("Mz", "mu", "sigma", "tau_max"):
            assert len(run[key]) == 2 and all(np.isfinite(run[key]))
        assert 0.0 <= run["saturated_fraction"] <= 1.0
        assert all(m >= mu >= 0 for m, mu in zip(run["Mz"], run["mu"], strict=True))


def test_npz_files_load_and_match_the_metrics(good_run):
    *_, out_dir = good_run
    metrics = json.loads((out_dir / "metrics.json").read_text())
    for name, run in metrics["runs"].items():
        result = dp.SimulationResult.load(out_dir / run["file"])
        assert result.controller == name
        assert result.robot == "two_link_planar"
        # what `dobac-pin play` needs to load the arm again
        assert result.meta["robot_source"] == "two_link_planar" and result.meta["lock"] == []
        assert result.n == 2000 and result.dt == 5e-4
        assert result.duration == pytest.approx(1.0)
        assert np.all(np.isfinite(result.z1))
        idx = dp.tracking_indices(result, metrics["window_s"])
        np.testing.assert_allclose(idx["Mz"], run["Mz"], rtol=1e-12)
        np.testing.assert_allclose(idx["mu"], run["mu"], rtol=1e-12)
        np.testing.assert_allclose(np.abs(result.tau).max(0), run["tau_max"], rtol=1e-12)
        assert np.mean(result.saturated) == pytest.approx(run["saturated_fraction"])


def test_good_run_prints_a_table_per_index(good_run):
    _, out, *_ = good_run
    for header in ("Mz [rad]", "mu [rad]", "sigma [rad]", "roughness [N m]"):
        assert header in out
    assert "joint1" in out and "joint2" in out
    rows = [line.split()[0] for line in out.splitlines() if line.strip()]
    assert rows.count("dobac") == 4 and rows.count("pd") == 4  # and the roughness ratio's line
    (ratios,) = [line for line in out.splitlines() if line.startswith("roughness ratio")]
    assert "dobac " in ratios and ratios.endswith("pd 1")


def test_dobac_beats_pd_on_the_paper_arm(good_run):
    *_, out_dir = good_run
    runs = json.loads((out_dir / "metrics.json").read_text())["runs"]
    assert np.all(np.array(runs["dobac"]["Mz"]) < np.array(runs["pd"]["Mz"]))


def test_force_writes_into_a_non_empty_folder(workdir, capsys):
    argv = simulate("--duration", "0.05", "--controllers", "pd", "--force", out="full")
    code, _, err = run_cli(argv, capsys)
    assert code == 0, err
    assert (workdir / "full" / "pd.npz").is_file()
    assert (workdir / "full" / "old.txt").is_file()  # --force writes beside, deletes nothing


def test_default_out_folder_and_window(workdir, capsys):
    argv = [
        "simulate",
        "--robot",
        "two_link_planar",
        "--duration",
        "0.1",
        "--window",
        "0.02",
        "--controllers",
        "ac",
        "--quiet",
    ]
    code, _, err = run_cli(argv, capsys)
    assert code == 0, err
    metrics = json.loads((workdir / "out" / "two_link_planar" / "metrics.json").read_text())
    assert metrics["window_s"] == pytest.approx(0.02)
    assert list(metrics["runs"]) == ["ac"]


def test_payload_and_config_reach_the_run(workdir, capsys):
    toml = "[law]\nk1 = 25.0\n[simulation]\ncontrollers = ['pd']\n"
    (workdir / "run.toml").write_text(toml)
    argv = simulate("--duration", "0.05", "--payload", "0.5@tool", "--config", "run.toml", out="p")
    code, _, err = run_cli(argv, capsys)
    assert code == 0, err
    runs = json.loads((workdir / "p" / "metrics.json").read_text())["runs"]
    assert list(runs) == ["pd"]


# --- Help and the robots list --------------------------------------------------------------


def subcommands() -> list[str]:
    for action in build_parser()._actions:
        if isinstance(action, argparse._SubParsersAction):
            return list(action.choices)
    return []


def test_every_subcommand_is_known():
    assert {"simulate", "robots"} <= set(subcommands())


@pytest.mark.parametrize(
    "argv",
    [["--help"], *[[name, "--help"] for name in subcommands()]],
    ids=lambda argv: " ".join(argv),
)
def test_help(argv, capsys):
    with pytest.raises(SystemExit) as info:
        main(argv)
    out, err = capsys.readouterr()
    assert info.value.code == 0
    assert out.startswith("usage: dobac-pin")
    assert err == ""


def test_simulate_help_lists_every_option(capsys):
    with pytest.raises(SystemExit):
        main(["simulate", "--help"])
    out = capsys.readouterr().out
    for option in (
        "--robot",
        "--controllers",
        "--duration",
        "--dt",
        "--window",
        "--reference",
        "--payload",
        "--lock",
        "--config",
        "--out",
        "--force",
    ):
        assert option in out


def test_help_through_the_command(tmp_path):
    proc = run_exe(["simulate", "--help"], tmp_path)
    assert proc.returncode == 0
    assert proc.stdout.startswith("usage: dobac-pin simulate")


def test_robots_lists_fixed_base_arms_with_joint_counts(capsys):
    """Loads every candidate model of example-robot-data: slow, so one test."""
    code, out, _ = run_cli(["robots"], capsys)
    assert code == 0
    arms_part, other_part = out.split("\nother fixed-base models (")
    rows = {}
    locks = {}
    for line in arms_part.splitlines()[2:]:
        if line.strip():
            name, joints, nq, nv, *rest = line.split()
            rows[name] = (int(joints), int(nq), int(nv))
            locks[name] = rest[rest.index("--lock") + 1] if "--lock" in rest else None
    assert rows["ur5"] == (6, 6, 6) and locks["ur5"] is None
    assert rows["panda"] == (8, 8, 8)  # listed with its mimic finger locked
    assert locks["panda"] == "panda_finger_joint2"
    assert rows["double_pendulum_continuous"] == (2, 4, 2)
    assert "solo8" not in rows and "talos" not in rows  # floating bases are not listed
    assert "allegro_left_hand" not in rows and "allegro_left_hand" in other_part
    assert out.splitlines()[-1].startswith(f"{len(rows)} arms")


# --- dobac-pin sweep -----------------------------------------------------------------------
def test_sweep_runs_the_grid_writes_jsonl_and_resumes(tmp_path, capsys):
    out = tmp_path / "sweep"
    argv = [
        "sweep",
        "--robot",
        "two_link_planar",
        "--grid",
        "payload=0,0.5",
        "--grid",
        "disturbance=1,2",
        "--controllers",
        "dobac,ac",
        "--duration",
        "0.2",
        "--workers",
        "2",
        "--out",
        str(out),
        "--quiet",
    ]
    code, stdout, err = run_cli(argv, capsys)
    assert code == 0, err
    records = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    assert len(records) == 8 and all("result" in r for r in records)
    assert {
        (r["params"]["controller"], r["params"]["payload"], r["params"]["disturbance"])
        for r in records
    } == {(c, p, d) for c in ("controller1", "controller2") for p in (0.0, 0.5) for d in (1.0, 2.0)}
    assert "max Mz" in stdout
    before = (out / "results.jsonl").read_text()
    code, _, _ = run_cli(argv, capsys)  # resumes: nothing to run, nothing duplicated
    assert code == 0 and (out / "results.jsonl").read_text() == before
    other = [*argv[:-3], "--out", str(out), "--quiet"]
    other[other.index("payload=0,0.5")] = "payload=0,1"
    code, _, err = run_cli(other, capsys)  # a different sweep into the same folder
    assert code == 2 and "another sweep" in err


@pytest.mark.parametrize(
    "grid, fragment",
    [
        ("mass=1,2", "NAME one of payload, disturbance"),
        ("payload=a,b", "values must be numbers"),
        ("disturbance=-1", "finite and >= 0"),
    ],
)
def test_sweep_bad_grid_is_one_line_exit_2(tmp_path, capsys, grid, fragment):
    code, _, err = run_cli(
        ["sweep", "--robot", "two_link_planar", "--grid", grid, "--out", str(tmp_path / "s")],
        capsys,
    )
    assert code == 2 and fragment in err and len(err.strip().splitlines()) == 1


# --- which study a run gets: what the user asked for, never the arm's name -----------------
def _metrics(out_dir: Path) -> dict:
    return json.loads((out_dir / "metrics.json").read_text())


def test_the_paper_arm_by_name_runs_the_study_and_a_copy_by_path_does_not(workdir, capsys):
    """The shipped name gets the paper's study (its 40 s, its gains); a user's URDF file of
    the same name, and the paper arm with a joint locked, get defaults from the model."""
    copy = workdir / "two_link_planar.urdf"
    copy.write_text(dp.builtin_urdf("two_link_planar").read_text())
    argv = ["simulate", "--controllers", "pd", "--quiet", "--dt", "1e-3"]
    code, _, err = run_cli([*argv, "--robot", "two_link_planar", "--out", "study"], capsys)
    assert code == 0, err
    assert _metrics(workdir / "study")["duration_s"] == 40.0  # the paper's study
    code, _, err = run_cli(
        [*argv, "--robot", str(copy), "--duration", "0.1", "--out", "copy"], capsys
    )
    assert code == 0, err
    copied = dp.SimulationResult.load(workdir / "copy" / "pd.npz")
    assert "study" not in copied.meta  # defaults derived from the model, not the study
    code, _, err = run_cli(
        [
            "simulate",
            "--robot",
            "two_link_planar",
            "--lock",
            "joint1",
            "--duration",
            "0.1",
            "--controllers",
            "dobac,pd",
            "--quiet",
            "--out",
            "locked",
        ],
        capsys,
    )
    assert code == 0, err
    locked = _metrics(workdir / "locked")["runs"]
    assert len(locked["dobac"]["Mz"]) == 1  # one joint left, and it runs
    code, _, err = run_cli(
        [
            "simulate",
            "--robot",
            "two_link_planar",
            "--lock",
            "joint1",
            "--study",
            "paper_simulation",
            "--out",
            "bad",
        ],
        capsys,
    )
    assert_one_line_error(code, err, "paper_simulation", "no joint locked")


def test_no_torque_limits_turns_off_both_the_plant_and_the_controller(workdir):
    """The flag does all it says: the actuators do not saturate, nor does the controller
    clip its own command (8 kg at the tip need 40 N m against the rig's 30 N m limit)."""
    from dobac_pin.cli.options import prepare_run

    base = ["simulate", "--robot", "single_link", "--payload", "8@tip", "--duration", "0.5"]
    for flags, limited in (([], True), (["--no-torque-limits"], False)):
        args = build_parser().parse_args([*base, *flags])
        arm, spec, reference = prepare_run(args)
        assert spec.plant.torque_limits is limited and spec.law.torque_limits is limited
        outcome = dp.run(spec.replace(controllers=("pd",)), arm=arm)
        result = outcome.results["pd"]
        assert bool(np.abs(result.tau).max() <= 30.0 + 1e-12) is limited
        assert bool(outcome.records["pd"]["saturated_fraction"] > 0) is limited


def test_a_sweep_over_an_edited_toml_file_is_another_sweep(workdir, capsys):
    """The sweep's identity holds the resolved specification and the files it read: an
    edited TOML file does not resume (and silently reuse) the old results."""
    (workdir / "gains.toml").write_text("[law]\nk1 = 30.0\n")
    argv = [
        "sweep",
        "--robot",
        "two_link_planar",
        "--grid",
        "payload=0",
        "--controllers",
        "pd",
        "--duration",
        "0.1",
        "--workers",
        "1",
        "--config",
        "gains.toml",
        "--out",
        "sw",
        "--quiet",
    ]
    code, _, err = run_cli(argv, capsys)
    assert code == 0, err
    (workdir / "gains.toml").write_text("[law]\nk1 = 2.0\nk2 = 1.0\n")
    code, _, err = run_cli(argv, capsys)
    assert_one_line_error(code, err, "another sweep")


def test_a_config_dt_is_held_to_the_duration_the_flag_gives(workdir):
    """`[law] dt = 0.003` with `--duration 0.3` on the 2-DOF arm is 100 ticks: accepted
    (it was refused, checked against the study's default 40 s before the flag applied)."""
    from dobac_pin.cli.options import prepare_run

    (workdir / "dt.toml").write_text("[law]\ndt = 0.003\n")
    args = build_parser().parse_args(
        ["simulate", "--robot", "two_link_planar", "--config", "dt.toml", "--duration", "0.3"]
    )
    spec = prepare_run(args)[1]
    assert (spec.duration, spec.law.dt) == (0.3, 0.003)
