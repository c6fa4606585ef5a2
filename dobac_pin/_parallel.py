"""Independent tasks on the machine's cores, in forked worker processes.

:func:`fork_map` runs ``fn(item)`` for each item, in order, on up to ``workers`` forked
processes, and returns the results in the items' order. A forked child starts at once
with everything the parent has loaded (Pinocchio, numba's compiled functions, the arm),
so it suits the few runs of one study, where a pool that imports the package again
would cost more than it saves. The functions and items are inherited, not pickled (a
closure is fine); only the results travel back, pickled.

It falls back to calling ``fn`` in this process, in order, when forking is not safe or
not worth it: one worker or one item, a platform without ``fork``, a pool's worker
process (a sweep's: its runs stay in it), or a process that already runs threads of its
own (Python's, or native ones beyond numpy's BLAS pool: forking a multi-threaded process
can deadlock the child). The results are the same either way, bit for bit: each task
runs the same code on the same inputs.

Each worker ends with its parent: on Linux ``PR_SET_PDEATHSIG`` sends it SIGKILL if the
parent dies (even by SIGKILL); the pool is terminated when the call ends or raises.
"""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing
import os
import signal
import sys
import threading
from collections.abc import Callable, Sequence
from typing import Any

import numpy  # noqa: F401 - first, so that its BLAS threads are in the baseline below

_TASKS: tuple[Callable, Sequence, Any] | None = None  # (fn, items, counters): inherited
_IN_TASK = False  # in a worker: whether it is running a task (see _exit_on_sigterm)
_STOPPING = False  # in a worker: SIGTERM came during a task
PR_SET_PDEATHSIG = 1


def cores() -> int:
    """The cores this process may run on (its CPU affinity where the system has one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def threads_running() -> int:
    """The threads of this process, native ones included where the system tells."""
    try:
        return len(os.listdir("/proc/self/task"))
    except OSError:  # pragma: no cover - no /proc
        return threading.active_count()


# The threads of a process that has imported numpy and nothing that starts threads of
# its own: the main one and the BLAS library's idle pool (OpenBLAS forks safely: it
# registers pthread_atfork handlers).
_BASELINE = threads_running()


def can_fork() -> bool:
    """Whether forking this process now is safe: a fork start method, no Python thread
    but the main one, and no native thread beyond those of the baseline (numpy's BLAS)."""
    return (
        "fork" in multiprocessing.get_all_start_methods()
        and not multiprocessing.current_process().daemon  # a pool's worker: no children
        and threading.active_count() == 1
        and threads_running() <= _BASELINE
    )


def die_with_parent() -> None:
    """Linux: the kernel kills this process (SIGKILL) when its parent dies."""
    if not sys.platform.startswith("linux"):
        return
    with contextlib.suppress(OSError, AttributeError):  # no libc prctl
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)


def _worker_start(parent: int) -> None:
    """A fork_map worker's initializer: end when the parent does."""
    die_with_parent()
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    # The pool ends its workers with SIGTERM. Between tasks it kills (the kernel's
    # default); during a task it unwinds the task first (_task), so that what the task was
    # writing is cleaned up (dobac_pin.io.write_atomic).
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _exit_on_sigterm(signum, frame):
    """A worker's SIGTERM: inside a task, unwind it (its ``finally`` and ``except
    BaseException`` blocks run), then end (:func:`_task`); between tasks, end at once (the
    worker may hold its queue's lock, which unwinding through multiprocessing's exit
    would wait for)."""
    global _STOPPING
    if not _IN_TASK:
        os._exit(128 + signum)
    _STOPPING = True
    raise SystemExit(128 + signum)


def _task(index: int):
    global _IN_TASK
    fn, items, counters = _TASKS  # type: ignore[misc]
    _IN_TASK = True
    signal.signal(signal.SIGTERM, _exit_on_sigterm)
    try:
        if counters is None:
            return fn(items[index])
        return fn(items[index], lambda done: counters.__setitem__(index, done))
    except SystemExit as stop:
        if _STOPPING:  # the task has unwound: end here, not through multiprocessing's exit
            os._exit(stop.code if isinstance(stop.code, int) else 1)
        raise
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        _IN_TASK = False


def fork_map(
    fn: Callable,
    items: Sequence,
    workers: int | None = None,
    progress: Callable[[int], None] | None = None,
    poll: float = 0.1,
) -> list:
    """``[fn(x) for x in items]``, computed on up to ``workers`` forked processes
    (None: one per core, at most one per item).

    With ``progress``, ``fn`` is called as ``fn(item, report)``, where ``report(done)``
    tells how far that task is (any count); ``progress(total)`` then receives, every
    ``poll`` seconds, the sum of the counts of all tasks. An exception in a task is
    raised here (the first in the items' order), after the pool is terminated.
    """
    global _TASKS
    items = list(items)
    n = min(len(items), workers if workers is not None else cores())
    if n <= 1 or not can_fork():
        if progress is None:
            return [fn(x) for x in items]
        done = [0] * len(items)
        out = []
        for i, x in enumerate(items):

            def report(count, i=i):
                done[i] = count
                progress(sum(done))

            out.append(fn(x, report))
        return out
    ctx = multiprocessing.get_context("fork")
    counters = ctx.Array("q", len(items), lock=False) if progress is not None else None
    _TASKS = (fn, items, counters)
    try:
        with ctx.Pool(n, initializer=_worker_start, initargs=(os.getpid(),)) as pool:
            pending = pool.map_async(_task, range(len(items)), chunksize=1)
            while not pending.ready():
                pending.wait(poll)
                if progress is not None:
                    progress(sum(counters))  # type: ignore[arg-type]
            results = pending.get()
            if progress is not None:
                progress(sum(counters))  # type: ignore[arg-type]
            # The workers end by themselves (close, join); terminate() (leaving the block)
            # then has no one to signal. Only a failure or an interruption signals them.
            pool.close()
            pool.join()
            return results
    finally:
        _TASKS = None
