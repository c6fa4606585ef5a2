"""A first run against a warm one: whole processes, measured in one run.

    python benchmarks/cold_start.py [--rounds 1] [--duration S] [--json FILE]

Each round, in a fresh numba cache folder (``NUMBA_CACHE_DIR``, so that nothing a
previous process compiled is found), times as whole processes (interpreter start,
imports, compilation or the cache's loading, the runs, every figure and file):
  cold           the main job (``dobac-pin paper simulation``) and ``dobac-pin simulate
                 --robot ur5`` each as the first command ever run: every kernel it
                 uses compiled on the way;
  warm           the same commands again, everything loaded from the cache;
  compile        ``dobac-pin compile`` in another fresh cache folder (the README's
                 set-up step), then
  after_compile  the two commands as the first runs after it;
  floor          a process that only runs two ticks of Controller 1 (DOBAC) on the
                 paper's fused tick, in a fresh cache and again: the difference is what
                 compiling DOBAC's kernel and that tick costs by itself, what any first run
                 of the main job pays at the least (numba compiles a function on one
                 core; nothing else in the run can use the other meanwhile).
Prints JSON: the median wall time [s] of each and its CPU time (user + system of the
process and its children: on a machine other jobs share, the steadier figure, as a
process waiting for a core spends none), per command cold / warm and after_compile /
warm of both (the target: at most 2; ``cold_met`` and ``after_compile_met`` say whether
each meets it, by wall time), and the load average at the start and the end (how much
the other jobs took of the two cores). ``--baseline DIR``: the same cold and warm
runs of another checkout (an earlier commit: ``git worktree add DIR COMMIT``), taken in
turn with this one's in each round, so both are measured in the same conditions (a
checkout without ``dobac-pin compile`` gets no compile step).
"""

from __future__ import annotations

import argparse
import os
import resource
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import emit, machine  # noqa: E402  (benchmarks/common.py)

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "dobac_pin.cli"]
TARGET = 2.0  # a first run's wall time over a warm one's, at most
# The floor's process: two ticks of Controller 1 on the paper's fused tick.
FLOOR = [
    sys.executable,
    "-c",
    "from dobac_pin.studies.precompile import warm_up; warm_up(('controller1', 'fused'))",
]


def commands(duration: float | None) -> dict[str, list[str]]:
    """The timed commands by name (their --out is added per run), at their default
    durations unless ``duration`` [s] is given."""
    length = [] if duration is None else ["--duration", str(duration)]
    return {
        "paper_simulation": [*CLI, "paper", "simulation", *length],
        "simulate_ur5": [*CLI, "simulate", "--robot", "ur5", *length],
    }


def cpu_of_children() -> float:
    """User + system time [s] of the finished child processes so far."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def timed(argv: list[str], cache: Path, root: Path = ROOT) -> tuple[float, float]:
    """Wall and CPU time [s] of ``argv`` run from the checkout ``root`` (its package
    first on the path) with numba's cache in ``cache``."""
    env = {
        **os.environ,
        "NUMBA_CACHE_DIR": str(cache),
        "MPLBACKEND": "Agg",
        "PYTHONPATH": str(root),
    }
    start, cpu = time.perf_counter(), cpu_of_children()
    proc = subprocess.run(argv, cwd=root, env=env, capture_output=True, text=True)
    wall, cpu = time.perf_counter() - start, cpu_of_children() - cpu
    if proc.returncode != 0:
        raise SystemExit(f"{shlex.join(argv)} failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
    return wall, cpu


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument(
        "--duration", type=float, default=None, help="each run's length [s] (default: theirs)"
    )
    parser.add_argument("--json", type=Path, help="write the JSON here too")
    parser.add_argument("--baseline", type=Path, help="another checkout, timed in turn")
    args = parser.parse_args(argv)
    if args.rounds < 1 or not (args.duration is None or args.duration > 0):
        parser.error("--rounds must be >= 1 and --duration > 0")
    work = Path(tempfile.mkdtemp(prefix="dobac_cold_start_"))
    runs = commands(args.duration)
    roots = {"this": ROOT} if args.baseline is None else {"this": ROOT, "baseline": args.baseline}
    walls = {
        tree: {name: {"cold": [], "warm": [], "after_compile": []} for name in runs}
        for tree in roots
    }
    compile_walls: dict[str, list[tuple[float, float]]] = {tree: [] for tree in roots}
    floors: list[tuple[float, float]] = []
    load_start = os.getloadavg()
    for k in range(args.rounds):
        cache = work / f"cache_floor_{k}"
        cold, warm = timed(FLOOR, cache), timed(FLOOR, cache)
        floors.append((cold[0] - warm[0], cold[1] - warm[1]))
        for tree, root in roots.items():
            for name, cmd in runs.items():
                cache = work / f"cache_{tree}_{k}_{name}"
                out = ["--out", str(work / f"out_{tree}_{k}_{name}"), "--quiet", "--force"]
                walls[tree][name]["cold"].append(timed([*cmd, *out], cache, root))
                walls[tree][name]["warm"].append(timed([*cmd, *out], cache, root))
            if not (root / "dobac_pin" / "cli" / "compile.py").is_file():
                continue
            cache = work / f"cache_{tree}_{k}_compiled"
            compile_walls[tree].append(timed([*CLI, "compile"], cache, root))
            for name, cmd in runs.items():
                out = ["--out", str(work / f"out_{tree}_{k}_{name}_c"), "--quiet", "--force"]
                walls[tree][name]["after_compile"].append(timed([*cmd, *out], cache, root))
    result: dict = {
        "machine": machine(),
        "rounds": args.rounds,
        "duration_s": args.duration,
        "target_first_over_warm": TARGET,
        "load_average": {"start": load_start[0], "end": os.getloadavg()[0]},
        "floor_dobac_compile_s": statistics.median(w for w, _ in floors),
        "floor_dobac_compile_cpu_s": statistics.median(c for _, c in floors),
    }
    for tree, root in roots.items():
        row_of: dict = {"root": str(root), "commands": {}}
        if compile_walls[tree]:
            row_of["compile_s"] = statistics.median(w for w, _ in compile_walls[tree])
            row_of["compile_cpu_s"] = statistics.median(c for _, c in compile_walls[tree])
        for name, kinds in walls[tree].items():
            row = {}
            for kind, w in kinds.items():
                if w:
                    row[f"{kind}_s"] = statistics.median(wall for wall, _ in w)
                    row[f"{kind}_cpu_s"] = statistics.median(cpu for _, cpu in w)
            for clock in ("", "_cpu"):
                warm = row[f"warm{clock}_s"]
                row[f"cold_over_warm{clock}"] = row[f"cold{clock}_s"] / warm
                if "after_compile_s" in row:
                    row[f"after_compile_over_warm{clock}"] = row[f"after_compile{clock}_s"] / warm
            row["cold_met"] = row["cold_over_warm"] <= TARGET
            if "after_compile_over_warm" in row:
                row["after_compile_met"] = row["after_compile_over_warm"] <= TARGET
            row_of["commands"][name] = row
        result[tree] = row_of
    return emit(result, args.json)


if __name__ == "__main__":
    sys.exit(main())
