"""The progress bar: in place on a terminal (tqdm), one line per run in a log, quiet when asked."""

import io
import os
import pty
import subprocess
import sys
from pathlib import Path

from dobac_pin._parallel import cores
from dobac_pin.progress import ProgressBar

ROOT = Path(__file__).resolve().parents[1]


class FakeTerminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def feed(bar: ProgressBar, total: int = 4000, calls: int = 100) -> None:
    """What the simulation loop does: a call every 1 % of the ticks, and one at the end."""
    every = max(1, total // calls)
    for k in range(total):
        if k % every == 0 or k == total - 1:
            bar(k + 1, total)


def test_terminal_draws_in_place_with_carriage_returns():
    stream = FakeTerminal()
    feed(ProgressBar("two_link_planar: dobac", stream=stream))
    text = stream.getvalue()
    assert text.count("\r") >= 2  # the first draw and the last redraw, over one line
    assert text.count("\n") == 1  # the finished bar is left, once
    last = text.rstrip("\n").rsplit("\r", 1)[-1]
    assert last.startswith("two_link_planar: dobac") and "100%" in last


def test_log_gets_one_line_per_run():
    stream = io.StringIO()
    for name in ("dobac", "pd"):
        feed(ProgressBar(f"ur5: {name}", stream=stream))
    lines = stream.getvalue().splitlines()
    assert len(lines) == 2
    assert lines[0].startswith("ur5: dobac: 4000/4000 in ") and lines[0].endswith(" s")
    assert "\r" not in stream.getvalue()


def test_log_gets_nothing_for_a_run_that_stops_early():
    stream = io.StringIO()
    bar = ProgressBar("ur5: dobac", stream=stream)
    for k in range(1, 50):
        bar(k, 100)
    assert stream.getvalue() == ""


def test_disabled_writes_nothing_even_on_a_terminal():
    stream = FakeTerminal()
    feed(ProgressBar("x", enabled=False, stream=stream))
    assert stream.getvalue() == ""


def test_resumed_count_starts_where_it_is():
    """A resumed sweep's first call already counts the points done before."""
    stream = FakeTerminal()
    bar = ProgressBar("sweep", stream=stream)
    bar(3, 10)
    bar(10, 10)
    draws = stream.getvalue().split("\r")[1:]
    assert "30%" in draws[0] and "3/10" in draws[0]
    assert "100%" in draws[-1] and "10/10" in draws[-1]


def cli(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(
        [sys.executable, "-m", "dobac_pin.cli", *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        timeout=600,
    )


def test_cli_progress_in_a_log_and_quiet(tmp_path):
    """stderr is a pipe here, as in a log: one line per run, or one for the runs that go
    side by side (on a machine of two cores or more); --quiet: nothing at all."""
    common = [
        "simulate",
        "--robot",
        "two_link_planar",
        "--controllers",
        "dobac,pd",
        "--duration",
        "0.5",
    ]
    loud = cli(*common, "--out", str(tmp_path / "loud"))
    assert loud.returncode == 0, loud.stderr
    lines = loud.stderr.splitlines()
    if cores() >= 2:
        assert len(lines) == 1, loud.stderr
        assert lines[0].startswith("two_link_planar: 2 runs: 2000/2000 in ")
    else:
        assert len(lines) == 2, loud.stderr
        assert lines[0].startswith("two_link_planar: dobac: 1000/1000 in ")
        assert lines[1].startswith("two_link_planar: pd: 1000/1000 in ")
    quiet = cli(*common, "--quiet", "--out", str(tmp_path / "quiet"))
    assert quiet.returncode == 0, quiet.stderr
    assert quiet.stderr == ""


def test_a_terminal_of_no_size_still_gets_its_bar():
    """A process whose standard error is a bare pty, which reports 0 x 0 (tqdm alone
    draws nothing there)."""
    master, slave = pty.openpty()
    assert os.get_terminal_size(slave) == (0, 0)
    code = (
        "from dobac_pin.progress import ProgressBar\n"
        "bar = ProgressBar('ur5: dobac')\n"
        "for k in range(0, 1001, 10):\n    bar(k, 1000)\n"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run(
        [sys.executable, "-c", code], stdout=subprocess.DEVNULL, stderr=slave, env=env, timeout=120
    )
    os.close(slave)
    text = os.read(master, 65536).decode()
    os.close(master)
    assert proc.returncode == 0
    assert text.count("\r") >= 2 and "ur5: dobac: 100%" in text and "1000/1000" in text
