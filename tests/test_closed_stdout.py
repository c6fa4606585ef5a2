"""A closed standard output (`dobac-pin ... | head`) does not stop a command: no traceback,
every output file written, the command's own exit status."""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from dobac_pin.cli.app import PipeGuard

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}
SIMULATE = ["simulate", "--robot", "two_link_planar", "--duration", "0.5", "--quiet"]


def _closed_stdout(argv: list[str], cwd: Path, stderr_too: bool = False):
    """Run the command with its standard output (and error) a pipe closed at once."""
    stderr = subprocess.STDOUT if stderr_too else subprocess.PIPE
    proc = subprocess.Popen(
        [sys.executable, "-m", "dobac_pin.cli", *argv],
        cwd=cwd,
        env=ENV,
        stdout=subprocess.PIPE,
        stderr=stderr,
    )
    proc.stdout.close()  # the reader is gone before the first line
    err = "" if stderr_too else proc.stderr.read().decode()
    code = proc.wait(timeout=600)
    if not stderr_too:
        proc.stderr.close()
    return code, err


def _files(folder: Path) -> set[str]:
    return {p.name for p in folder.iterdir()}


def test_simulate_with_a_closed_stdout_writes_every_file(tmp_path):
    code, err = _closed_stdout([*SIMULATE, "--out", "closed"], tmp_path)
    assert code == 0, err
    assert "Traceback" not in err and "Exception ignored" not in err and "Broken" not in err
    done = subprocess.run(
        [sys.executable, "-m", "dobac_pin.cli", *SIMULATE, "--out", "open"],
        cwd=tmp_path,
        env=ENV,
        capture_output=True,
        timeout=600,
    )
    assert done.returncode == 0
    assert _files(tmp_path / "closed") == _files(tmp_path / "open")  # the same files
    assert {"metrics.json", "report.html", "tracking.png", "pd.npz"} <= _files(tmp_path / "closed")
    runs = json.loads((tmp_path / "closed" / "metrics.json").read_text())["runs"]
    assert len(runs) == 4


def test_robots_with_a_closed_stdout(tmp_path):
    code, err = _closed_stdout(["robots"], tmp_path)
    assert code == 0 and err == ""


@pytest.mark.parametrize("stderr_too", [False, True], ids=["stdout", "stdout-and-stderr"])
def test_sweep_with_a_closed_stdout_records_every_run(tmp_path, stderr_too):
    argv = [
        "sweep",
        "--robot",
        "two_link_planar",
        "--grid",
        "payload=0,0.5",
        "--controllers",
        "pd",
        "--duration",
        "0.2",
        "--workers",
        "1",
        "--out",
        "sw",
    ]
    code, err = _closed_stdout(argv, tmp_path, stderr_too)
    assert code == 0, err
    assert "Traceback" not in err and "Exception ignored" not in err
    records = [json.loads(x) for x in (tmp_path / "sw" / "results.jsonl").read_text().splitlines()]
    assert sorted(r["params"]["payload"] for r in records) == [0.0, 0.5]
    assert all("result" in r for r in records)


def test_a_usage_error_with_a_closed_stdout_still_exits_2(tmp_path):
    code, err = _closed_stdout(
        ["simulate", "--robot", "two_link_planar", "--duration", "-1"], tmp_path
    )
    assert code == 2 and err.startswith("dobac-pin: ") and len(err.splitlines()) == 1


def test_the_guard_sends_what_follows_a_broken_pipe_to_devnull():
    read, write = os.pipe()
    os.close(read)
    stream = io.TextIOWrapper(io.BufferedWriter(io.FileIO(write, "w")), encoding="utf-8")
    guard = PipeGuard(stream)
    assert guard.write("x" * 100_000) == 100_000  # more than a pipe holds: EPIPE now
    guard.write("more\n")
    guard.flush()
    devnull = os.stat(os.devnull)
    now = os.fstat(write)
    assert (now.st_rdev, now.st_ino) == (devnull.st_rdev, devnull.st_ino)
    assert guard.isatty() is False and guard.fileno() == write  # the rest is the stream's
    stream.close()
