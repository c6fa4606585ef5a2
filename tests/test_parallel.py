"""dobac_pin._parallel.fork_map: the same results as a loop, in order, errors raised,
a serial fallback where forking is unsafe, and no worker left when the parent dies."""

import os
import signal
import subprocess
import sys
import textwrap
import threading
import time

import pytest
from procs import alive, gone

from dobac_pin._parallel import can_fork, fork_map


def square_and_pid(x):
    return x * x, os.getpid()


FORKED_CHECKS = """
import os, time
import numpy as np
from dobac_pin._parallel import can_fork, fork_map

assert can_fork()

def square_and_pid(x):
    return x * x, os.getpid()

out = fork_map(square_and_pid, range(7), workers=2)
assert [v for v, _ in out] == [x * x for x in range(7)], out
assert os.getpid() not in {pid for _, pid in out}, "ran here"

A = np.random.default_rng(0).normal(size=(50, 50))
def power(k):  # a closure over A: inherited by the fork, not pickled
    return np.linalg.matrix_power(A / 7.0, k)
assert all(np.array_equal(a, b) for a, b in
           zip(fork_map(power, range(1, 5), workers=2), [power(k) for k in range(1, 5)]))

seen = []
def counting(x, report):
    for i in range(1, 4):
        report(i)
        time.sleep(0.05)
    return x
assert fork_map(counting, range(4), workers=2, progress=seen.append, poll=0.02) == [0, 1, 2, 3]
assert seen[-1] == 12 and seen == sorted(seen), seen
print("ok")
"""


def test_forked_results_in_order_closures_arrays_and_progress():
    """In a fresh interpreter (the test process may hold other tests' threads, and then
    forks nothing): results in order from other processes, closures inherited, arrays
    back bit for bit, the progress counts summed."""
    proc = subprocess.run(
        [sys.executable, "-c", FORKED_CHECKS], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr


def test_one_worker_runs_here():
    out = fork_map(square_and_pid, [3, 4], workers=1)
    assert out == [(9, os.getpid()), (16, os.getpid())]


def fail_on_three(x):
    if x == 3:
        raise ValueError(f"bad item {x}")
    return x


@pytest.mark.parametrize("workers", [1, 2])
def test_an_error_in_a_task_is_raised(workers):
    with pytest.raises(ValueError, match="bad item 3"):
        fork_map(fail_on_three, range(5), workers=workers)


def test_a_running_thread_makes_it_serial():
    stop = threading.Event()
    thread = threading.Thread(target=stop.wait)
    thread.start()
    try:
        assert not can_fork()
        out = fork_map(square_and_pid, range(3), workers=2)
        assert {pid for _, pid in out} == {os.getpid()}
    finally:
        stop.set()
        thread.join()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_workers_end_with_their_parent(tmp_path, sig):
    code = textwrap.dedent(f"""
        import os, time
        from pathlib import Path
        from dobac_pin._parallel import fork_map
        def work(x):
            Path({str(tmp_path)!r}, f"{{x}}.tmp").write_text(str(os.getpid()))
            os.rename(Path({str(tmp_path)!r}, f"{{x}}.tmp"), Path({str(tmp_path)!r}, f"{{x}}.pid"))
            time.sleep(60)
        fork_map(work, range(2), workers=2)
    """)
    proc = subprocess.Popen([sys.executable, "-c", code])
    deadline = time.monotonic() + 60
    while len(list(tmp_path.glob("*.pid"))) < 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    pids = [int(p.read_text()) for p in tmp_path.glob("*.pid")]
    assert len(pids) == 2 and all(alive(p) for p in pids)
    proc.send_signal(sig)
    proc.wait(timeout=20)
    assert gone(pids, timeout=10)


STUDY_CHECK = """
import numpy as np
import dobac_pin as dp
from dobac_pin._parallel import can_fork

assert can_fork()
spec = dp.paper_simulation().with_duration(2.0)
arm = spec.load_arm()
one, two = dp.run(spec, arm=arm, workers=1), dp.run(spec, arm=arm, workers=2)
assert list(one.results) == list(two.results) == list(spec.controllers)
for name in spec.controllers:
    a, b = one.results[name], two.results[name]
    for series in ("t", "q", "v", "tau", "z1", "lumped_true", "lumped_hat", "value"):
        assert np.array_equal(getattr(a, series), getattr(b, series)), (name, series)
    timed = lambda r: {k: v for k, v in r.items() if k != "tick_cost_us"}  # a wall time
    assert timed(one.records[name]) == timed(two.records[name]), name
    assert one.records[name]["tick_cost_us"] > 0
print("ok")
"""


def test_a_study_run_side_by_side_equals_one_after_the_other():
    """dp.run with two workers (forked) gives the paper study's results bit for bit."""
    proc = subprocess.run(
        [sys.executable, "-c", STUDY_CHECK], capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr


REPEATED = """
import time
from dobac_pin._parallel import fork_map

def quick(x):
    return x + 1

for _ in range(40):  # each call ends its pool, idle workers included
    assert fork_map(quick, range(3), workers=2) == [1, 2, 3]
print("ok")
"""


def test_pools_end_their_idle_workers_without_hanging():
    """A pool's end terminates its workers, some idle between tasks: an idle worker ends
    at once (unwinding it through multiprocessing's exit could wait on its queue's lock:
    one main job in two hung that way)."""
    proc = subprocess.run(
        [sys.executable, "-c", REPEATED], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr
