"""``dobac-pin paper simulation | payload``: the paper's studies from the package itself
(a wheel has no scenarios/), and the scenario scripts as its callers."""

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from dobac_pin.cli import main

ROOT = Path(__file__).resolve().parents[1]


def run(*argv: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["PYTHONPATH"] = str(ROOT)
    return subprocess.run(
        [sys.executable, *argv], capture_output=True, text=True, env=env, cwd=cwd, timeout=600
    )


def cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return run("-m", "dobac_pin.cli", *args, cwd=cwd)


def one_line_error(code: int, err: str, *fragments: str) -> None:
    assert code == 2, err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("dobac-pin: error: "), err
    for fragment in fragments:
        assert fragment in lines[0], lines[0]


def in_process(argv, capsys) -> tuple[int, str, str]:
    """``dobac-pin ARGV`` in this process (--help: argparse's exit 0)."""
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def script(study: str):
    name = f"paper_{study}"
    spec = importlib.util.spec_from_file_location(name, ROOT / "scenarios" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_simulation_runs_from_the_package_outside_a_checkout(tmp_path):
    """From a folder with no scenarios/: the default --out is relative to it."""
    proc = cli("paper", "simulation", "--duration", "0.5", "--quiet", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""  # --quiet: no progress, and nothing went wrong
    out = tmp_path / "out" / "paper_simulation"
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["scenario"] == "paper_simulation" and metrics["duration_s"] == 0.5
    assert set(metrics["runs"]) == {"controller1", "controller2", "pd", "oracle"}
    assert metrics["paper"]["Mz"]["controller1"] == [0.0009, 0.0058]
    for name in metrics["runs"]:
        assert (out / f"{name}.npz").is_file()
    assert (out / "report.html").is_file() and (out / "tracking.png").is_file()
    assert "0.0058" in proc.stdout  # the paper's Mz beside ours
    assert "(no display: 5 figure(s) written, not shown)" in proc.stdout


def test_listed_in_the_help(capsys):
    code, out, _ = in_process(["--help"], capsys)
    assert code == 0 and "paper" in out
    for study in ("simulation", "payload"):
        default = f"out/paper_{study}"
        code, out, _ = in_process(["paper", study, "--help"], capsys)
        assert code == 0
        for option in ("--out", "--duration", "--force", "--html", "--no-show", "--quiet", default):
            assert option in out, (study, option)


@pytest.mark.parametrize(
    "args, fragments",
    [
        (["paper"], ["STUDY", "dobac-pin paper --help"]),
        (["paper", "figures"], ["invalid choice: 'figures'"]),
        (["paper", "simulation", "--duration", "0"], ["--duration = 0.0", "> 0"]),
        (["paper", "payload", "--duration", "nan"], ["--duration = nan", "finite"]),
        (["paper", "payload", "--duration", "abc"], ["invalid float value: 'abc'"]),
    ],
)
def test_bad_input_is_one_line(args, fragments, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code, _, err = in_process(args, capsys)
    one_line_error(code, err, *fragments)
    assert not (tmp_path / "out").exists()


def test_a_non_empty_out_is_refused_and_left_alone(tmp_path, capsys):
    old = tmp_path / "old"
    old.mkdir()
    (old / "notes.txt").write_text("mine")
    code, _, err = in_process(["paper", "payload", "--out", str(old)], capsys)
    one_line_error(code, err, str(old), "--force")
    assert [p.name for p in old.iterdir()] == ["notes.txt"]


@pytest.mark.parametrize("study", ["simulation", "payload"])
def test_the_scenario_scripts_are_the_command(study, capsys):
    """The script forwards its arguments to ``dobac-pin paper STUDY``: its usage, its
    errors and its exit status are the command's."""
    module = script(study)
    with pytest.raises(SystemExit) as help_exit:
        module.main(["--help"])
    assert help_exit.value.code == 0
    assert f"usage: dobac-pin paper {study}" in capsys.readouterr().out
    one_line_error(module.main(["--duration", "-1"]), capsys.readouterr().err, "--duration = -1.0")
