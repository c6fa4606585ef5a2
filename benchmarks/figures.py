"""How long the standard figures of a 6-joint run take to draw, as JSON.

    python benchmarks/figures.py [--duration 1] [--rounds 3] [--json FILE]

Runs UR5 for ``--duration`` s under the four default controllers (dobac, ac, pd, oracle:
what ``dobac-pin simulate --robot ur5`` runs), then draws ``viz.plots.standard_figures``
(tracking, errors, estimate, inputs, learning) ``--rounds`` times after one warm-up
round, in this process, and each figure alone. Prints, in seconds: the median of the
whole set (``standard_figures_s``), each figure's median (``figure_s``), the target (1 s
in all) and whether it is met, and the machine.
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
        whole = []
        for _ in range(args.rounds):
            start = time.perf_counter()
            plots.standard_figures(results, out, window=window)
            whole.append(time.perf_counter() - start)
        learning = {k: r for k, r in results.items() if r.wa_norm.any()}
        main_run = next(iter(learning.values()))
        figures = {
            "tracking": lambda: plots.plot_tracking(main_run, Path(out) / "t.png"),
            "errors": lambda: plots.plot_errors(results, Path(out) / "e.png", window=window),
            "estimate": lambda: plots.plot_estimates(results, Path(out) / "s.png"),
            "inputs": lambda: plots.plot_inputs(results, Path(out) / "i.png"),
            "learning": lambda: plots.plot_learning(learning, Path(out) / "l.png"),
        }
        each = {}
        for name, job in figures.items():
            times = []
            for _ in range(args.rounds):
                start = time.perf_counter()
                job()
                times.append(time.perf_counter() - start)
            each[name] = round(statistics.median(times), 4)
    total = statistics.median(whole)
    report = {
        "robot": "ur5",
        "joints": arm.nv,
        "runs": list(results),
        "duration_s": args.duration,
        "samples": int(next(iter(results.values())).n),
        "standard_figures_s": round(total, 4),
        "figure_s": each,
        "target_s": TARGET_S,
        "met": total <= TARGET_S,
        "machine": {
            "cpu": platform.processor() or platform.machine(),
            "cores": os.cpu_count(),
            "python": platform.python_version(),
            "matplotlib": plots.matplotlib.__version__,
        },
    }
    text = json.dumps(report, indent=2)
    print(text)
    if args.json is not None:
        args.json.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
