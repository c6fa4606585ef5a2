"""The main job against its yardstick, whole processes, measured in one run.

    python benchmarks/main_job.py [--rounds 3] [--duration 40] [--json FILE]
                                  [--command "python scenarios/paper_simulation.py"]

Times, as whole processes (interpreter start, imports, compilation caches, the runs,
every figure and file), in interleaved rounds:
  main_job           the README's main job: the paper simulation, all four controllers,
                     every figure, metrics.json, report.html and one file per run;
  numpy_controller1  benchmarks/numpy_controller1.py: Controller 1 alone, written the
                     plain way (numpy and Pinocchio in a Python loop), the same 40 s.
It prints JSON: the median wall time of each, their ratio against the target (the main
job in at most half the numpy Controller 1's time), the main job's output size in bytes
(per file and in total), and whether the numpy loop's Mz equals Controller 1's (the two
implement the same equations; they must agree to rounding).
"""

from __future__ import annotations

import argparse
import json
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET = 0.5  # the main job's wall time over the numpy Controller 1's, at most


def timed(argv: list[str]) -> float:
    start = time.perf_counter()
    proc = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"{shlex.join(argv)} failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
    return wall


def folder_size(folder: Path) -> dict[str, int]:
    return {
        str(p.relative_to(folder)): p.stat().st_size
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--duration", type=float, default=40.0)
    parser.add_argument(
        "--command",
        default=f"{sys.executable} scenarios/paper_simulation.py",
        help="the main job's command (its --out, --duration, --quiet are added)",
    )
    parser.add_argument("--json", help="write the JSON here too")
    args = parser.parse_args(argv)
    if args.rounds < 1 or not args.duration > 0:
        parser.error("--rounds must be >= 1 and --duration > 0")
    work = Path(tempfile.mkdtemp(prefix="dobac_main_job_"))
    numpy_json = work / "numpy.json"
    numpy_cmd = [
        sys.executable,
        str(ROOT / "benchmarks" / "numpy_controller1.py"),
        "--duration",
        str(args.duration),
        "--json",
        str(numpy_json),
    ]
    walls: dict[str, list[float]] = {"main_job": [], "numpy_controller1": []}
    out = work / "out"
    for k in range(args.rounds):
        main_cmd = [
            *shlex.split(args.command),
            "--out",
            str(out),
            "--duration",
            str(args.duration),
            "--quiet",
            *(["--force"] if k else []),
        ]
        walls["main_job"].append(timed(main_cmd))
        walls["numpy_controller1"].append(timed(numpy_cmd))
    median = {k: statistics.median(v) for k, v in walls.items()}
    ratio = median["main_job"] / median["numpy_controller1"]
    sizes = folder_size(out)
    numpy_mz = json.loads(numpy_json.read_text())["Mz"]
    metrics = json.loads((out / "metrics.json").read_text())
    c1 = metrics["runs"]["controller1"]["Mz"]
    result = {
        "rounds": args.rounds,
        "duration_s": args.duration,
        "wall_s": walls,
        "median_wall_s": median,
        "target": {"value": ratio, "max": TARGET, "met": ratio <= TARGET},
        "output_bytes": {"total": sum(sizes.values()), "files": sizes},
        "numpy_controller1_Mz": numpy_mz,
        "controller1_Mz": c1,
        "Mz_max_abs_difference": max(abs(a - b) for a, b in zip(numpy_mz, c1, strict=True)),
    }
    text = json.dumps(result, indent=1)
    print(text)
    if args.json:
        Path(args.json).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
