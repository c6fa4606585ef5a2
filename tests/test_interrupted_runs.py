"""A command stopped while its runs go on side by side (SIGTERM, SIGINT, SIGKILL):
no worker process stays, no temporary file stays, and, when it could clean up, no half
set of outputs stays (the folder it made is removed again)."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from procs import children, gone

EXE = Path(sys.executable).with_name("dobac-pin")
COMMAND = ["simulate", "--robot", "ur5", "--duration", "30", "--controllers", "dobac,pd", "--quiet"]


def start_and_wait_for_workers(out: Path) -> tuple[subprocess.Popen, list[int]]:
    # SIGINT as a terminal's Ctrl-C sends it (a shell's background job starts with it
    # ignored, and Python keeps it so)
    proc = subprocess.Popen(
        [str(EXE), *COMMAND, "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        workers = children(proc.pid)
        if len(workers) >= 2 and out.is_dir():
            time.sleep(1.0)  # the runs are under way
            return proc, sorted(children(proc.pid))
        if proc.poll() is not None:
            break
        time.sleep(0.05)
    proc.kill()
    raise AssertionError(f"no two workers appeared: {proc.communicate()}")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("sig, status", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_stopped_simulate_leaves_no_worker_and_no_outputs(tmp_path, sig, status):
    out = tmp_path / "out"
    proc, workers = start_and_wait_for_workers(out)
    assert len(workers) >= 2  # the two runs go on side by side
    proc.send_signal(sig)
    try:
        _, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    assert proc.returncode == status, err
    assert "Traceback" not in err
    said = "dobac-pin: terminated" if sig == signal.SIGTERM else "dobac-pin: interrupted"
    assert said in err.splitlines()
    assert gone(workers)
    assert not out.exists(), sorted(out.rglob("*"))  # it made the folder: removed again
    assert not list(tmp_path.rglob("*.tmp"))


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_a_killed_simulate_leaves_no_worker(tmp_path):
    out = tmp_path / "out"
    proc, workers = start_and_wait_for_workers(out)
    proc.kill()
    proc.communicate(timeout=60)
    assert gone(workers)  # PR_SET_PDEATHSIG: the kernel ends them


def test_a_sweep_value_that_makes_no_valid_plant_is_refused_before_any_run(tmp_path, capsys):
    from dobac_pin.cli import main

    out = tmp_path / "sweep"
    for grid in ("payload=0,1e300", "disturbance=1,1e300"):
        code = main(
            [
                "sweep",
                "--robot",
                "two_link_planar",
                "--grid",
                grid,
                "--controllers",
                "pd",
                "--duration",
                "0.2",
                "--quiet",
                "--out",
                str(out),
            ]
        )
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and "e+300" in err[0], err
        assert not out.exists()


def test_a_stopped_forced_run_says_which_earlier_files_it_overwrote(tmp_path, capsys):
    """--force into an earlier run's folder, then stopped: the files it added are removed,
    and the ones it rewrote (which cannot be restored) are named as mixing two runs."""
    import time as _time

    from dobac_pin.io import output_folder

    out = tmp_path / "o"
    out.mkdir()
    (out / "metrics.json").write_text("{}")
    (out / "report.html").write_text("old")
    with pytest.raises(KeyboardInterrupt), output_folder(out, force=True):
        _time.sleep(0.01)
        (out / "metrics.json").write_text('{"new": 1}')
        (out / "run.npz").write_bytes(b"x")
        raise KeyboardInterrupt
    err = capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "report.html"]
    assert "removed the 1 files" in err and "mixes 1 files of this run (metrics.json)" in err
