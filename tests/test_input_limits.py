"""Nothing a user types or a file holds may crash, exhaust the machine or silently change
the run (issue 12): sizes over the memory budget, degenerate values, half-done flags,
unwritable outputs. Each is refused before anything runs: exit status 2 and one line on
the command line, a ConfigError in Python."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import dobac_pin as dp
from dobac_pin._validation import (
    MEMORY_ENV,
    SizeLimitError,
    check_allocation,
    check_writable,
    memory_budget,
)
from dobac_pin.cli import main
from dobac_pin.exceptions import ConfigError
from dobac_pin.studies.toml import apply_toml

SHORT = ["--duration", "0.05", "--controllers", "pd", "--quiet"]


def cli(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def assert_refused(code, err, *fragments):
    assert code == 2, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("dobac-pin: error: ")
    for f in fragments:
        assert f in lines[0], lines[0]


@pytest.fixture
def here(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


def toml(path: Path, text: str) -> str:
    path.write_text(textwrap.dedent(text))
    return str(path)


# ----------------------------------------------------------------- class 1: sizes


BIG = {
    "tiny_dt": ["--dt", "1e-9"],
    "small_dt": ["--dt", "1e-6"],
    "long_run": ["--duration", "1e12"],
    "long_run_tiny_dt": ["--duration", "1e6", "--dt", "1e-7"],
}


@pytest.mark.parametrize("flags", BIG.values(), ids=BIG)
def test_run_over_budget_is_refused_with_a_remedy(here, capsys, flags):
    code, _, err = cli(["simulate", "--robot", "two_link_planar", "--quiet", *flags], capsys)
    assert_refused(code, err, "ticks", "of memory", "budget", "larger dt")
    assert not (here / "out").exists()


@pytest.mark.parametrize(
    "table",
    [
        "[law]\ndt = 1e-10\n",
        "[gains.dobac.actor_rbf]\nn_nodes = 100000000\n",
        "[gains.dobac.critic_rbf]\nn_nodes = 100000000\n",
        "[simulation]\nduration = 1e9\n",
    ],
)
def test_toml_sizes_over_budget_are_refused(here, capsys, table):
    path = toml(here / "big.toml", table)
    code, _, err = cli(
        ["simulate", "--robot", "two_link_planar", "--config", path, "--quiet"], capsys
    )
    assert_refused(code, err, "of memory", "budget")


def test_record_every_is_the_remedy_when_only_the_log_is_too_large(here, capsys, monkeypatch):
    monkeypatch.setenv(MEMORY_ENV, "256M")
    code, _, err = cli(
        ["simulate", "--robot", "two_link_planar", "--duration", "400", "--quiet"], capsys
    )
    assert_refused(
        code,
        err,
        "[simulation] record_every = ",
        "in the TOML file",
        "metrics then being over the kept ticks",
        "268 MB",
    )
    every = int(err.split("[simulation] record_every = ")[1].split()[0])
    path = toml(here / "e.toml", f"[simulation]\nrecord_every = {every}\n")
    spec = apply_toml(dp.paper_simulation().with_duration(400.0), dp.load_toml(path))
    spec.check_size(dp.load_arm("two_link_planar"))  # fits now


def test_python_api_refuses_before_allocating(monkeypatch):
    arm = dp.load_arm("two_link_planar")
    spec = dp.paper_simulation()
    with pytest.raises(SizeLimitError, match="ticks"):
        dp.run(spec.replace(law=spec.law.replace(dt=1e-9)), arm=arm)
    with pytest.raises(SizeLimitError, match="RBF"):
        dp.run(spec.with_gains({"dobac.actor_rbf.n_nodes": 10**9}), arm=arm)
    plant = dp.Plant(arm, spec.plant)
    ctl = dp.make_controller("pd", arm, spec.law, spec.reference, 1.0, gains=spec.gains)
    with pytest.raises(SizeLimitError):
        dp.simulate(plant, ctl, spec.reference, 1e13)
    from dobac_pin.control.rbf import rbf_centers

    with pytest.raises(SizeLimitError, match="fewer nodes"):
        rbf_centers(10**10, 4)


def test_batch_over_budget_is_refused(monkeypatch):
    monkeypatch.setenv(MEMORY_ENV, "1M")
    arm = dp.load_arm("two_link_planar")
    spec = dp.paper_simulation().with_duration(2.0)
    with pytest.raises(SizeLimitError, match="run"):
        dp.studies.run_batch([spec] * 8, "pd", arm)


def test_the_budget_is_one_documented_setting(monkeypatch):
    monkeypatch.delenv(MEMORY_ENV, raising=False)
    assert 0 < memory_budget() <= 4 * 2**30
    for text, value in (("2G", 2 * 2**30), ("512M", 512 * 2**20), ("1000", 1000), ("1.5k", 1536)):
        monkeypatch.setenv(MEMORY_ENV, text)
        assert memory_budget() == value
    for bad in ("lots", "-1G", "0", "1.2.3"):
        monkeypatch.setenv(MEMORY_ENV, bad)
        with pytest.raises(ConfigError, match=MEMORY_ENV):
            memory_budget()
    monkeypatch.setenv(MEMORY_ENV, "1k")
    with pytest.raises(SizeLimitError, match="do less"):
        check_allocation("a thing", 2048, "do less")
    check_allocation("a thing", 1024, "do less")
    with pytest.raises(SizeLimitError):
        check_allocation("a thing", float("nan"), "do less")


@pytest.mark.parametrize("fps", ["1e9", "1e7", "2001"])
def test_playback_frames_beyond_the_samples_are_refused(here, capsys, fps):
    # every tick kept in the file: 2000 samples/s (the default keeps 200)
    code, _, _ = cli(
        ["simulate", "--robot", "two_link_planar", *SHORT, "--out", "o", "--record-every", "1"],
        capsys,
    )
    assert code == 0
    code, _, err = cli(["play", "o/pd.npz", "--fps", fps, "--html", "x.html"], capsys)
    assert_refused(code, err, "--fps", "2000 samples/s")
    assert not (here / "x.html").exists()
    argv = [
        "simulate",
        "--robot",
        "two_link_planar",
        "--duration",
        "20",
        "--controllers",
        "pd",
        "--quiet",
        "--out",
        "p",
        "--html",
        "p.html",
        "--fps",
        fps,
    ]
    code, _, err = cli(argv, capsys)
    assert_refused(code, err, "--fps", "samples/s")
    assert not (here / "p").exists()


def test_playback_frames_over_budget_are_refused(here, capsys, monkeypatch):
    code, _, _ = cli(
        ["simulate", "--robot", "two_link_planar", *SHORT, "--out", "o", "--record-every", "1"],
        capsys,
    )
    assert code == 0
    monkeypatch.setenv(MEMORY_ENV, "1M")
    code, _, err = cli(["play", "o/pd.npz", "--fps", "1000", "--html", "x.html"], capsys)
    assert_refused(code, err, "playback", "frames", "a lower --fps (at most")
    assert not (here / "x.html").exists()
    monkeypatch.setenv(MEMORY_ENV, "256M")
    argv = [
        "simulate",
        "--robot",
        "two_link_planar",
        "--duration",
        "100",
        "--controllers",
        "pd",
        "--quiet",
        "--out",
        "p",
        "--html",
        "p.html",
        "--fps",
        "1000",
    ]
    code, _, err = cli(argv, capsys)
    assert_refused(code, err, "a playback of 100 s", "budget")
    assert not (here / "p").exists()


WORST = [
    ["--dt", "1e-9"],
    ["--duration", "1e12"],
    ["--config", "big.toml"],
    ["--config", "dt.toml"],
]


def test_worst_cases_peak_below_500_mb(here):
    """Each worst case runs in a fresh process whose only children they are; the peak
    resident size of those children (RUSAGE_CHILDREN) must stay under 500 MB."""
    toml(here / "big.toml", "[gains.dobac.actor_rbf]\nn_nodes = 100000000\n")
    toml(here / "dt.toml", "[law]\ndt = 1e-10\n")
    cases = [["simulate", "--robot", "ur5", "--quiet", *flags] for flags in WORST]
    script = textwrap.dedent(f"""
        import resource, subprocess, sys
        codes = [subprocess.run([sys.executable, "-m", "dobac_pin.cli", *argv],
                                capture_output=True).returncode for argv in {cases!r}]
        print(codes, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
    """)
    out = subprocess.run(
        [sys.executable, "-c", script],
        capture_output=True,
        text=True,
        cwd=here,
        timeout=600,
        check=True,
    ).stdout.split("]")
    assert out[0] == "[2, 2, 2, 2"
    assert int(out[1]) < 500 * 1024  # [kB]


# ----------------------------------------------------------------- class 3: degenerate values

DEGENERATE = {
    "dt_is_the_run": (["--dt", "1", "--duration", "1"], ">= 2 ticks"),
    "dt_beyond_the_run": (["--dt", "2", "--duration", "1"], "shorter than dt"),
    "window_below_a_tick": (["--window", "1e-9"], "one recorded sample"),
    "window_beyond_the_run": (["--window", "30", "--duration", "1"], "longer than the run"),
    "same_joint_locked_twice": (["--lock", "joint1,joint1"], "twice"),
    "no_controller": (["--controllers", ","], "at least one controller"),
    "empty_controllers": (["--controllers", ""], "at least one controller"),
    "unknown_controller": (["--controllers", "nosuch"], "unknown controller"),
    "duplicate_controller": (["--controllers", "pd,pd"], "twice"),
    "nan_dt": (["--dt", "nan"], "--dt"),
    "inf_duration": (["--duration", "inf"], "--duration"),
    "negative_window": (["--window", "-1"], "--window"),
    "nan_payload": (["--payload", "nan@link2"], "--payload"),
    "nan_fps": (["--fps", "nan"], "--fps"),
    "empty_q_home": (["--q-home", ""], "--q-home"),
    "inf_q_home": (["--q-home", "inf,0"], "--q-home"),
}


@pytest.mark.parametrize("flags, fragment", DEGENERATE.values(), ids=DEGENERATE)
def test_degenerate_flags_are_refused(here, capsys, flags, fragment):
    code, _, err = cli(["simulate", "--robot", "two_link_planar", "--quiet", *flags], capsys)
    assert_refused(code, err, fragment)
    assert not (here / "out").exists()


DEGENERATE_TOML = {
    "no_controllers": ("[simulation]\ncontrollers = []\n", "at least one controller"),
    "empty_name": ("[simulation]\ncontrollers = ['']\n", "controller names"),
    "nan_gain": ("[law]\nk1 = nan\n", "finite"),
    "inf_gain": ("[law]\nk2 = inf\n", "finite"),
    "nan_in_a_vector": ("[gains.dobac]\nQ = [1.0, nan]\n", "finite"),
    "nan_friction": ("[plant.friction]\nviscous = nan\n", "finite"),
    "nan_duration": ("[simulation]\nduration = nan\n", "finite"),
    "negative_record_every": ("[simulation]\nrecord_every = -3\n", "record_every"),
    "zero_nodes": ("[gains.dobac.actor_rbf]\nn_nodes = 0\n", "n_nodes"),
    "negative_substeps": ("[plant]\nsubsteps = -1\n", "substeps"),
    "unknown_table": ("[nosuch]\nx = 1\n", "unknown key"),
    "unknown_key": ("[plant]\nfrixion = 1\n", "unknown key"),
    "unknown_nested": (
        "[gains.dobac.actor_rbf]\nnodes = 3\n",
        "did you mean 'gains.dobac.actor_rbf.n_nodes'",
    ),
    "unknown_arm_key": ("[arm]\nhome = 'mid'\n", "unknown key"),
}


@pytest.mark.parametrize("text, fragment", DEGENERATE_TOML.values(), ids=DEGENERATE_TOML)
def test_degenerate_toml_values_are_refused(here, capsys, text, fragment):
    path = toml(here / "c.toml", text)
    code, _, err = cli(["simulate", "--robot", "two_link_planar", "--config", path, *SHORT], capsys)
    assert_refused(code, err, fragment)
    with pytest.raises(ConfigError):
        spec = apply_toml(dp.paper_simulation(), dp.load_toml(path))
        spec.check_joint_vectors(dp.load_arm("two_link_planar"))


# ----------------------------------------------------------------- class 5: strict TOML, flags

WRONG_TYPES = {
    "bool_as_string": ("[plant]\ntorque_limits = 'no'\n", "true or false"),
    "bool_as_int": ("[law]\ntorque_limits = 0\n", "true or false"),
    "int_as_float": ("[simulation]\nrecord_every = 2.0\n", "integer"),
    "int_as_bool": ("[plant]\nsubsteps = true\n", "integer"),
    "nodes_as_float": ("[gains.dobac.critic_rbf]\nn_nodes = 10.5\n", "integer"),
    "float_as_string": ("[law]\nk1 = '30'\n", "number"),
    "float_as_bool": ("[law]\ndt = true\n", "number"),
    "string_as_number": ("[plant]\nintegrator = 4\n", "string"),
    "vector_of_bools": ("[gains.dobac]\nR = [true, false]\n", "array"),
    "vector_as_string": ("[gains.dobac]\nQ = '50'\n", "array"),
    "table_as_number": ("[gains.dobac]\nactor_rbf = 3\n", "table"),
    "controllers_as_number": ("[simulation]\ncontrollers = 3\n", "controller names"),
    "q_home_as_bool": ("[arm]\nq_home = true\n", "mid"),
    "too_long_per_joint": ("[gains.dobac]\nQ = [1.0, 2.0, 3.0]\n", "1 or 2 entries"),
    "too_long_friction": ("[plant.friction]\ncoulomb = [1.0, 2.0, 3.0]\n", "1 or 2 entries"),
}


@pytest.mark.parametrize("text, fragment", WRONG_TYPES.values(), ids=WRONG_TYPES)
def test_toml_types_are_strict(here, capsys, text, fragment):
    path = toml(here / "c.toml", text)
    code, _, err = cli(["simulate", "--robot", "two_link_planar", "--config", path, *SHORT], capsys)
    assert_refused(code, err, fragment)


def test_toml_accepts_an_integer_for_a_float(here):
    path = toml(here / "c.toml", "[law]\nk1 = 30\n[gains.dobac]\nQ = 50\nbeta = 100\n")
    spec = apply_toml(dp.paper_simulation(), dp.load_toml(path))
    assert spec.law.k1 == 30.0 and spec.gains["controller1"].Q == (50.0,)
    assert spec.gains["controller1"].beta == 100.0 and type(spec.gains["controller1"].beta) is float


def test_no_torque_limits_turns_off_plant_and_controller(here, capsys):
    """k1 = 1e9 asks for torques far beyond the effort limits: with --no-torque-limits no
    tick is saturated and the torque exceeds the limits; without it, both clip."""
    path = toml(here / "k.toml", "[law]\nk1 = 1e9\n")
    base = [
        "simulate",
        "--robot",
        "single_link",
        "--config",
        path,
        "--duration",
        "0.01",
        "--controllers",
        "dobac,pd",
        "--quiet",
        "--record-every",
        "1",
    ]
    assert cli([*base, "--out", "free", "--no-torque-limits"], capsys)[0] in (0, 1)
    assert cli([*base, "--out", "clipped"], capsys)[0] in (0, 1)
    limit = dp.load_arm("single_link").effort_limits()
    assert np.all(np.isfinite(limit))
    for name in ("dobac", "pd"):
        free = dp.SimulationResult.load(here / "free" / f"{name}.npz")
        clipped = dp.SimulationResult.load(here / "clipped" / f"{name}.npz")
        assert not free.saturated.any()
        assert np.abs(free.tau).max() > 10 * limit.max()
        assert clipped.saturated.any()
        assert np.abs(clipped.tau).max() <= limit.max() + 1e-12


# ----------------------------------------------------------------- class 6: outputs first

UNWRITABLE = {
    "html_under_a_file": ["--html", "a_file/x.html"],
    "html_is_a_folder": ["--html", "folder/"],
    "html_in_proc": ["--html", "/proc/x.html"],
    "out_under_a_file": ["--out", "a_file/o"],
    "out_in_proc": ["--out", "/proc/dobac-pin-o"],
}


@pytest.mark.parametrize("flags", UNWRITABLE.values(), ids=UNWRITABLE)
def test_unwritable_outputs_are_refused_before_the_first_tick(here, capsys, flags):
    (here / "a_file").write_text("x")
    (here / "folder").mkdir()
    (here / "folder" / "pd.html").mkdir()  # what folder/ resolves to for the run pd
    argv = [
        "simulate",
        "--robot",
        "two_link_planar",
        "--duration",
        "20",
        "--controllers",
        "pd",
        "--quiet",
        *flags,
    ]
    if "--out" not in flags:
        argv += ["--out", "o"]
    code, out, err = cli(argv, capsys)
    assert_refused(
        code,
        err,
        "cannot be written" if "proc" in str(flags) or "a_file" in str(flags) else "folder",
    )
    assert out == ""  # nothing ran
    assert sorted(p.name for p in here.iterdir()) == ["a_file", "folder"]


def test_play_refuses_an_unwritable_html_before_loading(here, capsys):
    (here / "a_file").write_text("x")
    assert cli(["simulate", "--robot", "two_link_planar", *SHORT, "--out", "o"], capsys)[0] == 0
    code, _, err = cli(["play", "o/pd.npz", "--html", "a_file/x.html"], capsys)
    assert_refused(code, err, "--html", "cannot be written")


def test_check_writable_leaves_nothing_behind(tmp_path):
    check_writable("--out", tmp_path / "a" / "b", folder=True)
    check_writable("--html", tmp_path / "x.html")
    assert list(tmp_path.iterdir()) == []
    (tmp_path / "f").write_text("")
    with pytest.raises(ConfigError, match="is a file"):
        check_writable("--out", tmp_path / "f", folder=True)


@pytest.mark.parametrize(
    "flags, fragment",
    [
        (["--dt", "1", "--duration", "1", "--window", "1"], ">= 2 ticks"),
        (["--dt", "0.6", "--duration", "1.2", "--window", "1"], None),
        (["--dt", "0.6", "--duration", "1", "--window", "1"], "would last 1.2 s"),
        (["--dt", "3e-4", "--duration", "20"], "whole number of control periods"),
    ],
)
def test_a_run_of_one_tick_or_a_fraction_is_refused(here, capsys, flags, fragment):
    code, _, err = cli(
        [
            "simulate",
            "--robot",
            "two_link_planar",
            "--quiet",
            "--controllers",
            "pd",
            "--out",
            "o",
            *flags,
        ],
        capsys,
    )
    if fragment is None:  # two ticks of 0.6 s, exactly the run asked for
        assert code == 0, err
        assert dp.SimulationResult.load(here / "o" / "pd.npz").duration == pytest.approx(1.2)
    else:
        assert_refused(code, err, fragment)


@pytest.mark.parametrize("substeps", [10**8, 10**6])
def test_integrator_steps_over_the_limit_are_refused(here, capsys, substeps):
    path = toml(here / "s.toml", f"[plant]\nsubsteps = {substeps}\n")
    code, out, err = cli(
        ["simulate", "--robot", "two_link_planar", "--config", path, "--quiet"], capsys
    )
    assert_refused(code, err, "integrator steps", "fewer substeps")
    assert out == ""


def test_playback_limits_hold_in_python_too(tmp_path):
    """write_html from Python refuses the frame rates the CLI refuses: above the run's
    sample rate, or over the memory budget, before anything is built."""
    from dobac_pin.viz.playback import write_html

    spec = dp.paper_simulation().with_duration(0.05).replace(controllers=("pd",))
    outcome = dp.run(spec)
    result, arm = outcome.results["pd"], spec.load_arm()
    for fps in (1e9, 2001.0, float("nan"), -1.0):
        with pytest.raises(ConfigError, match="fps"):
            write_html(result, arm, tmp_path / "x.html", fps=fps)
    assert not (tmp_path / "x.html").exists()
    write_html(result, arm, tmp_path / "ok.html", fps=30.0)
    assert (tmp_path / "ok.html").stat().st_size > 0
