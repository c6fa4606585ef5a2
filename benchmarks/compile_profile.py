"""Where a first run's compile time goes: every function numba compiles, timed.

    python benchmarks/compile_profile.py [--controller controller1] [--kind fused]
                                         [--top 15] [--json FILE]

Runs two ticks of one controller on one kind of tick of the paper's simulation
(:func:`dobac_pin.studies.precompile.warm_up`: what a first run of it compiles) in this
process, with numba's cache in a fresh folder (``NUMBA_CACHE_DIR``, set before numba is
imported), and records numba's compile events (``numba.core.event``, "numba:compile"):
for each compiled function, how many signatures it compiled and its CPU time [s] (this
thread's: a shared machine's other jobs do not count), inclusive of the functions it
compiled on the way (its callees, compiled when it is typed) and exclusive of them.
Prints JSON: the totals and the ``--top`` functions by
exclusive time.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

os.environ["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="dobac_compile_profile_")
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(1, str(Path(__file__).resolve().parents[1]))

from common import emit, machine  # noqa: E402  (benchmarks/common.py)
from numba.core import event  # noqa: E402

from dobac_pin.studies.precompile import warm_up  # noqa: E402


class CompileTimes(event.Listener):
    """Each compile's function, inclusive and exclusive CPU time [s], in order."""

    def __init__(self) -> None:
        self.open: list[list] = []  # [name, start, callees' time] of the compiles under way
        self.rows: list[tuple[str, float, float]] = []

    def on_start(self, ev) -> None:
        py = ev.data["dispatcher"].py_func
        self.open.append([f"{py.__module__}.{py.__qualname__}", time.thread_time(), 0.0])

    def on_end(self, ev) -> None:
        name, start, callees = self.open.pop()
        total = time.thread_time() - start
        if self.open:
            self.open[-1][2] += total
        self.rows.append((name, total, total - callees))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--controller", default="controller1")
    parser.add_argument("--kind", default="fused", choices=("fused", "stepper", "sensed"))
    parser.add_argument("--top", type=int, default=15)
    parser.add_argument("--json", type=Path, help="write the JSON here too")
    args = parser.parse_args(argv)
    times = CompileTimes()
    event.register("numba:compile", times)
    start = time.process_time()
    warm_up((args.controller, args.kind))
    cpu = time.process_time() - start
    by_name: dict[str, dict] = defaultdict(lambda: {"signatures": 0, "cpu_s": 0.0, "incl_s": 0.0})
    for name, total, own in times.rows:
        row = by_name[name]
        row["signatures"] += 1
        row["cpu_s"] += own
        row["incl_s"] = max(row["incl_s"], total)
    top = sorted(by_name.items(), key=lambda item: -item[1]["cpu_s"])[: args.top]
    return emit(
        {
            "machine": machine(),
            "load_average": os.getloadavg()[0],
            "controller": args.controller,
            "kind": args.kind,
            "warm_up_cpu_s": cpu,
            "functions": len(by_name),
            "signatures": len(times.rows),
            "compile_cpu_s": sum(own for _, _, own in times.rows),
            "top_by_own_cpu": {name: {k: round(v, 3) for k, v in row.items()} for name, row in top},
        },
        args.json,
    )


if __name__ == "__main__":
    sys.exit(main())
