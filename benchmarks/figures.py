"""How long the standard figures of a 6-joint run take to draw, as JSON.

    python benchmarks/figures.py [--duration 1] [--rounds 3] [--json FILE]

Runs UR5 for ``--duration`` s under the four default controllers (dobac, ac, pd, oracle:
what ``dobac-pin simulate --robot ur5`` runs), then draws ``viz.plots.standard_figures``
(tracking, errors, estimate, inputs, learning) ``--rounds`` times after one warm-up
round (as ``dobac-pin simulate`` does: side by side on the cores where it can fork), and
each figure alone in this process. Prints, in seconds: the median wall time of the whole
set (``standard_figures_s``) and its CPU time in this process and its children
(``standard_figures_cpu_s``), each figure's median wall and CPU time (``figure_s``,
``figure_cpu_s``), the target (1 s in all) and whether it is met, and the machine with
its load average (a shared machine's wall times grow with its load; CPU times less).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import dobac_pin as dp
from dobac_pin.studies import defaults_for
from dobac_pin.viz import plots

TARGET_S = 1.0  # [s] the whole set of a 6-joint run (issue 22)


def _cpu() -> float:
    """CPU seconds of this process and its finished children (the forked figures)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=1.0, help="[s] of the UR5 run")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--json", type=Path, help="also write the JSON here")
    args = parser.parse_args(argv)

    arm = dp.load_arm("ur5")
    spec = defaults_for(arm).replace(duration=args.duration, window=None)
    results = dp.run(spec, arm=arm, progress=False).results
    window = spec.metric_window
    with tempfile.TemporaryDirectory() as out:
        plots.standard_figures(results, out, window=window)  # warm-up: fonts, caches
        whole, whole_cpu = [], []
        for _ in range(args.rounds):
            start, cpu = time.perf_counter(), _cpu()
            plots.standard_figures(results, out, window=window)
            whole.append(time.perf_counter() - start)
            whole_cpu.append(_cpu() - cpu)
        learning = {k: r for k, r in results.items() if r.wa_norm.any()}
        main_run = next(iter(learning.values()))
        figures = {
            "tracking": lambda: plots.plot_tracking(main_run, Path(out) / "t.png"),
            "errors": lambda: plots.plot_errors(results, Path(out) / "e.png", window=window),
            "estimate": lambda: plots.plot_estimates(results, Path(out) / "s.png"),
            "inputs": lambda: plots.plot_inputs(results, Path(out) / "i.png"),
            "learning": lambda: plots.plot_learning(learning, Path(out) / "l.png"),
        }
        each, each_cpu = {}, {}
        for name, job in figures.items():
            times, cpus = [], []
            for _ in range(args.rounds):
                start, cpu = time.perf_counter(), _cpu()
                job()
                times.append(time.perf_counter() - start)
                cpus.append(_cpu() - cpu)
            each[name] = round(statistics.median(times), 4)
            each_cpu[name] = round(statistics.median(cpus), 4)
    total = statistics.median(whole)
    report = {
        "robot": "ur5",
        "joints": arm.nv,
        "runs": list(results),
        "duration_s": args.duration,
        "samples": int(next(iter(results.values())).n),
        "standard_figures_s": round(total, 4),
        "standard_figures_cpu_s": round(statistics.median(whole_cpu), 4),
        "figure_s": each,
        "figure_cpu_s": each_cpu,
        "figures_cpu_sum_s": round(sum(each_cpu.values()), 4),
        "target_s": TARGET_S,
        "met": total <= TARGET_S,
        "machine": {
            "cpu": platform.processor() or platform.machine(),
            "cores": os.cpu_count(),
            "python": platform.python_version(),
            "matplotlib": plots.matplotlib.__version__,
            "load_average": [round(x, 2) for x in os.getloadavg()],
        },
    }
    text = json.dumps(report, indent=2)
    print(text)
    if args.json is not None:
        args.json.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
