"""Shared by the process tests: a process's children and descendants read from /proc
(Linux), and whether processes have ended (gone, or zombies: killed, not yet reaped),
as the package's own sweep watch tells it (dobac_pin.studies._pool._identity)."""

from __future__ import annotations

import time
from pathlib import Path

from dobac_pin.studies._pool import _identity


def children(pid: int) -> set[int]:
    """The children of every thread of ``pid``."""
    found = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            found.update(int(c) for c in (task / "children").read_text().split())
        except OSError:
            pass  # the thread (or the process) has just ended
    return found


def descendants(pid: int) -> set[int]:
    found, frontier = set(), [pid]
    while frontier:
        kids = children(frontier.pop()) - found
        found |= kids
        frontier.extend(kids)
    return found


def alive(pid: int) -> bool:
    return _identity(pid) is not None


def gone(pids, timeout: float = 15.0) -> bool:
    """Whether every process of ``pids`` ends within ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while any(alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    return not any(alive(p) for p in pids)
