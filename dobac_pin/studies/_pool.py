"""A sweep's own process pool, whose workers end when the sweep does, however it ends.

A plain ProcessPoolExecutor's workers outlive a sweep killed by a signal: they block on
their task queue forever (each holds both ends of its pipe, so they never see the end of
it), reparented to process 1. Here every worker

- asks Linux to kill it when its parent dies (``PR_SET_PDEATHSIG``; with a forkserver the
  parent is the server process, which exits when the sweep does), and
- runs a thread that checks every POLL seconds that the sweep process itself is still
  there (the same pid and start time, not a zombie), and ends the worker when it is not:
  the robust way, on any POSIX system, whichever process started the worker.

A sweep interrupted by an exception (Ctrl-C, SIGTERM, which the command line turns into
SystemExit, an error) terminates its workers at once, :func:`stop_workers`, instead of
waiting for the runs in flight (a resume runs them again).
"""

from __future__ import annotations

import multiprocessing
import os
import threading
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from contextlib import suppress

from .._parallel import cores, die_with_parent

POLL = 0.5  # [s] how often a worker checks that its sweep is alive
WORKERS_PER_CORE = 4  # the most worker processes a pool gets per core of the machine


def max_workers_limit() -> int:
    """The most worker processes a sweep starts: WORKERS_PER_CORE per core. The runs are
    numerical and CPU-bound: more workers than that only cost memory and start-up time."""
    return WORKERS_PER_CORE * cores()


def _identity(pid: int) -> str | None:
    """What tells the process ``pid`` apart from a later one given the same pid: its start
    time (field 22 of /proc/PID/stat), "" where there is no /proc; None if it is gone or a
    zombie (killed, not yet reaped by its parent)."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            fields = f.read().rsplit(b")", 1)[1].split()
    except FileNotFoundError:
        if os.path.isdir("/proc/self"):
            return None
        try:  # no /proc (macOS, BSD): only whether the pid exists
            os.kill(pid, 0)
        except ProcessLookupError:
            return None
        except PermissionError:
            pass
        return ""
    except OSError:
        return None
    return None if fields[0] in (b"Z", b"X") else fields[19].decode()


def _watch(pid: int, identity: str | None) -> None:
    while _identity(pid) == identity:
        time.sleep(POLL)
    os._exit(1)  # the sweep is gone: nobody will collect this worker's result


def _worker_init(sweep_pid: int, sweep_identity: str | None) -> None:
    """Each worker's initializer: end with the sweep (see the module's docstring), and say
    its warnings in one line each, as the command line does (no source line)."""
    die_with_parent()
    warnings.formatwarning = _one_line
    threading.Thread(
        target=_watch, args=(sweep_pid, sweep_identity), name="dobac-pin-sweep-watch", daemon=True
    ).start()


def _one_line(message, category, filename, lineno, line=None) -> str:
    return f"{category.__name__}: {message}\n"


def context():
    """How the pool starts its workers: from a clean server process where the platform has
    one (forkserver), never by forking this one, whose numba threads (from a batched
    rollout run here before) a forked worker would inherit in a broken state."""
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")


def own_pool(max_workers: int) -> ProcessPoolExecutor:
    """A process pool of ``max_workers`` whose workers end when this process does."""
    if os.name != "posix":  # pragma: no cover - os.kill(pid, 0) would end pid on Windows
        return ProcessPoolExecutor(max_workers=max_workers, mp_context=context())
    me = os.getpid()
    return ProcessPoolExecutor(
        max_workers=max_workers,
        mp_context=context(),
        initializer=_worker_init,
        initargs=(me, _identity(me)),
    )


def stop_workers(pool: ProcessPoolExecutor) -> None:
    """Terminate the pool's workers now, their runs unfinished, and shut the pool down."""
    if hasattr(pool, "terminate_workers"):  # Python >= 3.14
        pool.terminate_workers()
        return
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        with suppress(OSError, ValueError, AttributeError):  # already gone, or closed
            process.terminate()
