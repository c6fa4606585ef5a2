"""What a user types never silently changes the run (issue 12): a single-value option
given twice is refused, --lock accumulates, a --package-dir must be a folder,
--record-every is bounded by the run, `paper` checks every output path before the first
tick and leaves nothing behind, and the sweep's table gives Mz in the joints' units.
Every refusal: one line ``dobac-pin: error: ...``, exit status 2, nothing written."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from figure_capture import slider_urdf

from dobac_pin.cli import build_parser, main
from dobac_pin.cli.options import check_record_every
from dobac_pin.cli.scenario import parse_scenario_args, scenario_parser
from dobac_pin.cli.sweep import max_by_unit
from dobac_pin.exceptions import ConfigError
from dobac_pin.sim.result import SimulationResult
from dobac_pin.studies.presets import paper_simulation


@pytest.fixture
def workdir(tmp_path, monkeypatch) -> Path:
    """An empty working directory (and a regular file beside it, ``../a_file``)."""
    (tmp_path / "a_file").write_text("not a folder")
    (tmp_path / "cwd").mkdir()
    monkeypatch.chdir(tmp_path / "cwd")
    return tmp_path / "cwd"


def refused(argv, capsys, *fragments) -> str:
    """Run the command: exit status 2, one line on stderr holding ``fragments``."""
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 2, (out, err)
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("dobac-pin: error: "), err
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


def nothing_written(folder: Path) -> None:
    assert list(folder.iterdir()) == []


# --------------------------------------------------------------------------- repeats

SIMULATE = ["simulate", "--robot", "two_link_planar", "--quiet"]
PAPER = ["paper", "simulation", "--no-show", "--quiet"]
PLAY = ["play", "run.npz"]
SWEEP = ["sweep", "--robot", "two_link_planar", "--grid", "payload=0", "--out", "s", "--quiet"]

REPEATS = [
    (SIMULATE, "--robot", "single_link", "two_link_planar"),
    (SIMULATE, "--duration", "1", "2"),
    (SIMULATE, "--controllers", "pd", "dobac"),
    (SIMULATE, "--dt", "0.001", "0.0005"),
    (SIMULATE, "--window", "1", "2"),
    (SIMULATE, "--reference", "sine", "minjerk"),
    (SIMULATE, "--config", "a.toml", "b.toml"),
    (SIMULATE, "--q-home", "mid", "0,0"),
    (SIMULATE, "--out", "a", "b"),
    (SIMULATE, "--record-every", "1", "2"),
    (SIMULATE, "--html", "a.html", "b.html"),
    (SIMULATE, "--fps", "10", "20"),
    (SIMULATE, "--study", "paper_simulation", "paper_payload"),
    (PAPER, "--out", "a", "b"),
    (PAPER, "--duration", "1", "2"),
    (PAPER, "--html", "a", "b"),
    (PAPER, "--record-every", "1", "2"),
    (PLAY, "--fps", "10", "20"),
    (PLAY, "--speed", "1", "2"),
    (PLAY, "--html", "a.html", "b.html"),
    (PLAY, "--robot", "single_link", "two_link_planar"),
    (PLAY, "--zmq-url", "tcp://127.0.0.1:6000", "tcp://127.0.0.1:6001"),
    (SWEEP, "--payload-frame", "tool", "link2"),
    (SWEEP, "--workers", "1", "2"),
    (SWEEP, "--executor", "process", "dask"),
    (SWEEP, "--out", "a", "b"),
    (SWEEP, "--duration", "1", "2"),
]


@pytest.mark.parametrize(
    "base, flag, first, second", REPEATS, ids=[f"{b[0]}{f}" for b, f, _, _ in REPEATS]
)
def test_a_single_value_option_given_twice_is_refused(workdir, capsys, base, flag, first, second):
    line = refused(
        [*base, flag, first, flag, second],
        capsys,
        f"{flag} is given twice",
        first,
        second,
        "give it once",
    )
    assert f"dobac-pin {base[0]}" in line
    nothing_written(workdir)


def test_the_same_value_twice_is_refused_too(workdir, capsys):
    refused([*SIMULATE, "--duration", "1", "--duration", "1"], capsys, "--duration is given twice")


def test_a_parser_parses_again_without_remembering(workdir):
    """What was given is tracked per parse: the same parser takes the option once more."""
    parser = build_parser()
    for value in ("1", "2", "3"):
        assert parser.parse_args([*SIMULATE, "--duration", value]).duration == float(value)


def test_defaults_are_untouched():
    parser = build_parser()
    sim = parser.parse_args(SIMULATE)
    assert (sim.duration, sim.dt, sim.out, sim.record_every) == (None, None, None, None)
    assert (sim.lock, sim.package_dir, sim.payload, sim.fps, sim.speed) == ([], [], [], 30.0, 1.0)
    paper = parser.parse_args(PAPER)
    assert (paper.duration, paper.out, paper.html, paper.record_every) == (
        40.0,
        Path("out/paper_simulation"),
        None,
        None,
    )
    play = parser.parse_args(PLAY)
    assert (play.lock, play.package_dir, play.fps, play.html) == (None, None, 30.0, None)
    sweep = parser.parse_args(SWEEP)
    assert (sweep.executor, sweep.workers, sweep.payload_frame) == ("process", None, None)
    # A default list is not shared between parses (extend and append copy it).
    parser.parse_args([*SIMULATE, "--lock", "joint1", "--payload", "1@tool"])
    again = parser.parse_args(SIMULATE)
    assert again.lock == [] and again.payload == []


@pytest.mark.parametrize("base", [SIMULATE, SWEEP, PLAY], ids=lambda b: b[0])
def test_lock_accumulates(base):
    parser = build_parser()
    repeated = parser.parse_args([*base, "--lock", "a", "--lock", "b,c"])
    assert repeated.lock == ["a", "b", "c"]
    assert repeated.lock == parser.parse_args([*base, "--lock", "a,b,c"]).lock


def test_lock_given_twice_reaches_the_arm(workdir, capsys):
    """Both --lock flags reach the loader: the same joint twice is refused there."""
    refused(
        [*SIMULATE, "--lock", "joint1", "--lock", "joint1", "--duration", "0.1"],
        capsys,
        "joint1",
        "twice",
    )
    nothing_written(workdir)


def test_repeatable_options_stay_repeatable(tmp_path):
    (tmp_path / "m1").mkdir()
    (tmp_path / "m2").mkdir()
    args = build_parser().parse_args(
        [
            *SIMULATE,
            "--payload",
            "1@tool",
            "--payload",
            "2@link2",
            "--package-dir",
            str(tmp_path / "m1"),
            "--package-dir",
            str(tmp_path / "m2"),
        ]
    )
    assert [(p.mass, p.frame) for p in args.payload] == [(1.0, "tool"), (2.0, "link2")]
    assert args.package_dir == [str(tmp_path / "m1"), str(tmp_path / "m2")]


def test_a_grid_axis_given_twice_keeps_the_sweeps_message(workdir, capsys):
    refused(
        [*SWEEP, "--grid", "payload=1"],
        capsys,
        "--grid",
        "given twice",
        "put all its values in one --grid payload=",
    )
    nothing_written(workdir)


def test_a_scenario_script_refuses_a_repeat_too(workdir, capsys):
    parser = scenario_parser("A scenario.\n", "out/x", 20.0)
    with pytest.raises(SystemExit) as exit_:
        parse_scenario_args(parser, ["--duration", "1", "--duration", "2"])
    assert exit_.value.code == 2
    assert "--duration is given twice" in capsys.readouterr().err
    nothing_written(workdir)


# --------------------------------------------------------------------------- --package-dir


@pytest.mark.parametrize("base", [SIMULATE, SWEEP, PLAY], ids=lambda b: b[0])
@pytest.mark.parametrize(
    "where, what", [("nonexistent", "does not exist"), ("../a_file", "is a file")]
)
def test_package_dir_must_be_a_folder(workdir, capsys, base, where, what):
    refused(
        [*base, "--package-dir", where],
        capsys,
        "--package-dir",
        where,
        what,
        "existing mesh folder",
    )
    nothing_written(workdir)


# --------------------------------------------------------------------------- --record-every


def test_record_every_beyond_the_run_is_refused(workdir, capsys):
    """0.1 s at dt = 5e-4 s: 200 ticks."""
    argv = [*SIMULATE, "--controllers", "pd", "--duration", "0.1", "--out", "o"]
    refused(
        [*argv, "--record-every", "201"],
        capsys,
        "--record-every",
        "201",
        "200 control ticks",
        "N <= 200",
    )
    refused([*argv, "--record-every", "1" + "0" * 23], capsys, "--record-every", "N <= 200")
    nothing_written(workdir)


def test_record_every_at_the_bound_is_accepted(workdir, capsys):
    code = main(
        [
            *SIMULATE,
            "--controllers",
            "pd",
            "--duration",
            "0.1",
            "--out",
            "o",
            "--record-every",
            "200",
        ]
    )
    assert code == 0, capsys.readouterr().err
    result = SimulationResult.load(workdir / "o" / "pd.npz")
    assert result.meta["saved_every"] == 200


def test_record_every_counts_the_recorded_ticks():
    """A run that records every 10th tick has a tenth of the samples to decimate."""
    spec = paper_simulation().with_duration(1.0).replace(record_every=10)  # 2000 ticks
    check_record_every(200, spec)
    with pytest.raises(ConfigError, match="2000 control ticks, 200 of them recorded"):
        check_record_every(201, spec)


def test_paper_takes_record_every(workdir, capsys):
    code = main([*PAPER, "--duration", "0.2", "--out", "p", "--record-every", "4"])
    assert code == 0, capsys.readouterr().err
    for name in ("controller1", "controller2", "pd", "oracle"):
        result = SimulationResult.load(workdir / "p" / f"{name}.npz")
        assert result.meta["saved_every"] == 4
        assert np.allclose(np.diff(result.t), 4 * 5e-4)
    refused(
        [*PAPER, "--duration", "0.2", "--out", "q", "--record-every", "401"],
        capsys,
        "--record-every",
        "N <= 400",
    )
    assert not (workdir / "q").exists()


# --------------------------------------------------------------------------- paper's outputs


@pytest.mark.parametrize("study", ["simulation", "payload"])
@pytest.mark.parametrize("html", ["/proc/nope", "../a_file/play"])
def test_paper_refuses_a_bad_html_before_running(workdir, capsys, study, html):
    refused(
        ["paper", study, "--no-show", "--quiet", "--duration", "0.2", "--out", "p", "--html", html],
        capsys,
        "--html",
        "cannot be written",
    )
    nothing_written(workdir)  # no --out folder: nothing ran


@pytest.mark.parametrize("study", ["simulation", "payload"])
def test_a_refused_paper_run_leaves_no_folder(workdir, capsys, study):
    refused(
        ["paper", study, "--no-show", "--quiet", "--duration", "1e12", "--out", "p"],
        capsys,
        "memory",
    )
    refused(
        ["paper", study, "--no-show", "--quiet", "--duration", "0.2", "--out", "../a_file/p"],
        capsys,
        "--out",
        "a_file",
    )
    refused(
        ["paper", study, "--no-show", "--quiet", "--duration", "nan", "--out", "p"],
        capsys,
        "--duration",
    )
    nothing_written(workdir)


def test_paper_refuses_a_non_empty_out_without_force(workdir, capsys):
    (workdir / "p").mkdir()
    (workdir / "p" / "old.txt").write_text("earlier")
    refused([*PAPER, "--duration", "0.2", "--out", "p"], capsys, "not empty", "--force")
    assert [x.name for x in (workdir / "p").iterdir()] == ["old.txt"]


# --------------------------------------------------------------------------- sweep's units


def test_max_by_unit_keeps_rad_and_metres_apart():
    record = {"Mz": [0.1, 7.0, 0.3], "units": {"Mz": ["rad", "m", "rad"]}}
    assert max_by_unit(record, ["rad", "rad", "rad"]) == {"rad": 0.3, "m": 7.0}
    assert max_by_unit({"Mz": [0.1, 7.0]}, ["m", "rad"]) == {"m": 0.1, "rad": 7.0}


def test_sweep_table_on_a_mixed_arm_gives_mz_per_unit(workdir, capsys):
    urdf = slider_urdf(workdir.parent)
    code = main(
        [
            "sweep",
            "--robot",
            str(urdf),
            "--grid",
            "disturbance=1,2",
            "--controllers",
            "pd",
            "--duration",
            "0.2",
            "--workers",
            "1",
            "--out",
            "s",
            "--quiet",
        ]
    )
    out, err = capsys.readouterr()
    assert code == 0, err
    lines = out.splitlines()
    head = next(x for x in lines if x.startswith("controller"))
    assert "max Mz [rad]" in head and "max Mz [m]" in head
    records = [json.loads(x) for x in (workdir / "s" / "results.jsonl").read_text().splitlines()]
    for rec in records:
        yaw, slide = rec["result"]["Mz"]
        assert rec["result"]["units"]["Mz"] == ["rad", "m"]
        row = next(x for x in lines if x.split()[:2] == ["pd", f"{rec['params']['disturbance']:g}"])
        assert [float(x) for x in row.split()[2:]] == pytest.approx([yaw, slide], rel=1e-3)


def test_sweep_table_on_a_revolute_arm_says_rad(workdir, capsys):
    code = main(
        [
            *SWEEP[:-3],
            "--controllers",
            "pd",
            "--duration",
            "0.1",
            "--workers",
            "1",
            "--out",
            "s",
            "--quiet",
        ]
    )
    out, err = capsys.readouterr()
    assert code == 0, err
    head = next(x for x in out.splitlines() if x.startswith("controller"))
    assert head.endswith("max Mz [rad]") and "[m]" not in head
