"""A sweep's processes end with it: SIGTERM or SIGKILL of a running sweep leaves no worker
(nor forkserver) behind; a killed sweep's temporary files go on resume; two sweeps into
one file at the same time are refused.

The processes are found through /proc (Linux): the sweep's descendants are recorded while
it runs, then each must be gone (or a zombie: ended, waiting for process 1 to reap it)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dobac_pin.exceptions import ConfigError
from dobac_pin.studies import _pool
from dobac_pin.studies.sweep import read_records, sweep

sys.path.insert(0, str(Path(__file__).parent))
import sweep_functions  # noqa: E402
from procs import children, descendants  # noqa: E402

pytestmark = pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}
GONE_WITHIN = 10.0  # [s] the bound asserted; the report gives the times measured


def _start(pid: int) -> str | None:
    """The process's start time, None if it has ended (gone, or a zombie)."""
    return _pool._identity(pid)


def _wait_for(predicate, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def _imported(pid: int) -> bool:
    """Whether the process has loaded Pinocchio (a worker past importing dobac_pin)."""
    try:
        return b"pinocchio" in Path(f"/proc/{pid}/maps").read_bytes()
    except OSError:
        return False


def _running_sweep(argv: list[str], workers: int, cwd: Path):
    """Start a sweep, wait until its forkserver has ``workers`` workers past their imports
    (the kill then tests the workers' end, not an import's length); its descendants."""
    proc = subprocess.Popen(
        argv, cwd=cwd, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )

    def enough():
        if proc.poll() is not None:
            raise AssertionError(f"the sweep ended early: {proc.communicate()}")
        found = descendants(proc.pid)
        ready = [p for p in found if len([c for c in children(p) if _imported(c)]) >= workers]
        return found if ready else None

    found = _wait_for(enough, 120, f"{workers} workers")
    time.sleep(1.0)  # let them start on their runs
    return proc, {pid: _start(pid) for pid in found | descendants(proc.pid)}


def _seconds_until_gone(processes: dict[int, str | None], t0: float) -> float:
    def all_gone():
        return all(_start(pid) != start for pid, start in processes.items())

    _wait_for(all_gone, GONE_WITHIN, f"the processes {sorted(processes)} to end")
    return time.monotonic() - t0


def _cli_sweep(out: Path) -> list[str]:
    """Long runs (100 s of simulated time each), two workers, one run per worker."""
    return [
        sys.executable,
        "-m",
        "dobac_pin.cli",
        "sweep",
        "--robot",
        "two_link_planar",
        "--grid",
        "payload=0,0.5",
        "--controllers",
        "pd",
        "--duration",
        "100",
        "--workers",
        "2",
        "--no-batch",
        "--quiet",
        "--out",
        str(out),
    ]


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_killing_a_cli_sweep_ends_its_workers_and_forkserver(tmp_path, sig):
    proc, processes = _running_sweep(_cli_sweep(tmp_path / "sw"), 2, tmp_path)
    assert len(processes) >= 3  # the forkserver and its two workers (and a resource tracker)
    t0 = time.monotonic()
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=GONE_WITHIN)
    elapsed = _seconds_until_gone(processes, t0)
    print(f"{sig.name}: {len(processes)} processes gone {elapsed:.2f} s after the signal")
    assert proc.returncode == (128 + sig if sig == signal.SIGTERM else -sig)
    assert "Traceback" not in err
    assert len(read_records(tmp_path / "sw" / "results.jsonl")) < 2  # a whole file


def test_killing_a_library_sweep_ends_its_workers(tmp_path):
    """A sweep in a user's script (no signal handler of ours), killed outright."""
    script = f"""
import sys
sys.path.insert(0, {str(Path(__file__).parent)!r})
import sweep_functions
from dobac_pin.studies.sweep import sweep
params = [{{"i": i, "log": {str(tmp_path)!r}, "sleep": 60}} for i in range(3)]
sweep(sweep_functions.slow_logged, params, max_workers=3, progress=False)
"""
    proc, processes = _running_sweep([sys.executable, "-c", script], 3, tmp_path)
    t0 = time.monotonic()
    proc.kill()
    proc.wait()
    elapsed = _seconds_until_gone(processes, t0)
    print(f"library sweep, SIGKILL: {len(processes)} processes gone {elapsed:.2f} s after")


def test_a_worker_ends_when_the_sweep_process_is_gone_even_if_its_parent_lives(tmp_path):
    """The watch thread alone (its parent here is alive; only the 'sweep' dies)."""
    sweep_proc = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    worker = subprocess.Popen(
        [
            sys.executable,
            "-c",
            (
                "import sys, time; from dobac_pin.studies import _pool; "
                f"_pool._worker_init({sweep_proc.pid}, _pool._identity({sweep_proc.pid})); "
                "print('ready', flush=True); time.sleep(60)"
            ),
        ],
        env=ENV,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert worker.stdout.readline().strip() == "ready"
        time.sleep(2 * _pool.POLL)
        assert worker.poll() is None  # the sweep is alive: the worker stays
        t0 = time.monotonic()
        sweep_proc.kill()
        sweep_proc.wait()
        assert worker.wait(timeout=GONE_WITHIN) == 1
        print(f"watch thread: worker gone {time.monotonic() - t0:.2f} s after the sweep")
    finally:
        for p in (sweep_proc, worker):
            if p.poll() is None:
                p.kill()
                p.wait()


def test_a_zombie_or_a_reused_pid_is_not_the_sweep():
    me = os.getpid()
    assert _pool._identity(me) not in (None, "")
    zombie = subprocess.Popen(["true"])
    _wait_for(lambda: _pool._identity(zombie.pid) is None, 10, "the child to end")
    zombie.wait()
    assert _pool._identity(2**22 + 12345) is None  # beyond pid_max: no such process


def test_resume_removes_our_stale_temporaries_only(tmp_path):
    """A sweep killed while writing leaves .results.jsonl.XXXXXXXX.tmp (write_atomic's
    temporary); the next sweep into that file removes it, and nothing else."""
    out = tmp_path / "results.jsonl"
    sweep(sweep_functions.square, [{"x": 1}], out=out, max_workers=1, progress=False)
    stale = tmp_path / ".results.jsonl.k3_ab9xz.tmp"
    stale.write_text('{"key": "half a rec')
    kept = [
        tmp_path / name
        for name in (
            ".results.jsonl.notours",
            ".other.jsonl.k3_ab9xz.tmp",
            ".results.jsonl.k3_ab9xz.tmp.bak",
            "results.jsonl.k3ab9xzz.tmp",
        )
    ]
    for path in kept:
        path.write_text("a user's file")
    records = sweep(
        sweep_functions.square, [{"x": 1}, {"x": 2}], out=out, max_workers=1, progress=False
    )
    assert [r["result"]["y"] for r in records] == [1, 4]
    assert not stale.exists()
    assert all(p.read_text() == "a user's file" for p in kept)
    assert not (tmp_path / ".results.jsonl.lock").exists()  # released and removed


def test_a_second_sweep_into_the_same_file_at_the_same_time_is_refused(tmp_path):
    out = tmp_path / "results.jsonl"
    script = f"""
import sys
sys.path.insert(0, {str(Path(__file__).parent)!r})
import sweep_functions
from dobac_pin.studies.sweep import sweep
params = [{{"i": i, "log": {str(tmp_path)!r}, "sleep": 30}} for i in range(2)]
sweep(sweep_functions.slow_logged, params, out={str(out)!r}, max_workers=2, progress=False)
"""
    proc, _ = _running_sweep([sys.executable, "-c", script], 2, tmp_path)
    try:
        with pytest.raises(ConfigError, match="being written by another sweep"):
            sweep(sweep_functions.square, [{"x": 1}], out=out, progress=False)
    finally:
        proc.kill()
        proc.wait()
    # The lock goes with the killed process: the file can be swept into again.
    records = sweep(sweep_functions.square, [{"x": 1}], out=out, max_workers=1, progress=False)
    assert records[0]["result"]["y"] == 1
