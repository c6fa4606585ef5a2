"""How long the standard figures take to draw, for the paper's 2-joint run and a 6-joint
run, as JSON.

    python benchmarks/figures.py [--duration 1] [--rounds 3] [--turns 1]
                                 [--baseline DIR] [--json FILE]

Simulates two cases once: ``paper_2joint``, the paper's study (two-link arm, 40 s, its
four controllers: what ``dobac-pin paper simulation`` draws, the paper's Mz included),
and ``ur5_6joint``, UR5 for ``--duration`` s under the four default controllers (dobac,
ac, pd, oracle: what ``dobac-pin simulate --robot ur5`` runs). Then, in a fresh process
per case and turn, draws ``viz.plots.standard_figures`` (tracking, errors, estimate,
inputs, learning) ``--rounds`` times after one warm-up round (as the commands do: side by
side on the cores where the process can fork), and each figure alone in that process
``--rounds`` times.

``--baseline DIR`` (another checkout's root, e.g. ``git archive HEAD~1 | tar -x -C DIR``)
draws the same results with that checkout's package in the same turns, in turn with
this one (A B A B ...: a shared machine's speed drifts), and adds ``ratio``: this
checkout's times over the baseline's.

Prints, per case, in seconds: the median wall time of the whole set
(``standard_figures_s``) and its CPU time in the process and its forked children
(``standard_figures_cpu_s``), the same set drawn in the one process, one figure after
the other (``one_process_s``, ``one_process_cpu_s``: what drawing side by side
gains or costs), each figure's median wall and CPU time drawn alone
(``figure_s``, ``figure_cpu_s``), the files written; the target (the 6-joint set in 1 s)
and whether it is met; the machine with its load average before and after (a shared
machine's wall times grow with its load, CPU times less).
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET_S = 1.0  # [s] the whole set of a 6-joint run (issue 22)
CASES = ("paper_2joint", "ur5_6joint")
SCALARS = (
    "standard_figures_s",
    "standard_figures_cpu_s",
    "one_process_s",
    "one_process_cpu_s",
    "figures_cpu_sum_s",
)


def _cpu() -> float:
    """CPU seconds of this process and its finished children (the forked figures)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def _timed(job, rounds: int) -> tuple[float, float]:
    """Median wall and CPU seconds of ``rounds`` calls of ``job``."""
    walls, cpus = [], []
    for _ in range(rounds):
        start, cpu = time.perf_counter(), _cpu()
        job()
        walls.append(time.perf_counter() - start)
        cpus.append(_cpu() - cpu)
    return round(statistics.median(walls), 4), round(statistics.median(cpus), 4)


def measure(case_file: Path, rounds: int) -> dict:
    """One case's times, drawn by the ``dobac_pin`` this process imports."""
    from dobac_pin.viz import plots

    case = pickle.loads(case_file.read_bytes())
    results, window, paper_mz = case["results"], case["window"], case["paper_mz"]
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)

        def standard() -> None:
            plots.standard_figures(results, out, window=window, paper_mz=paper_mz)

        standard()  # warm-up: fonts, caches
        written = sorted(p.name for p in out.iterdir())
        whole, whole_cpu = _timed(standard, rounds)
        forking = plots.fork_map
        plots.fork_map = lambda fn, items, workers=None: [fn(x) for x in items]
        try:  # the same set drawn in this process, one figure after the other
            alone, alone_cpu = _timed(standard, rounds)
        finally:
            plots.fork_map = forking
        learning = {k: r for k, r in results.items() if r.wa_norm.any()} or dict(results)
        main_run = next(iter(learning.values()))
        figures = {
            "tracking": lambda: plots.plot_tracking(main_run, out / "t.png"),
            "errors": lambda: plots.plot_errors(
                results, out / "e.png", window=window, paper_mz=paper_mz
            ),
            "estimate": lambda: plots.plot_estimates(results, out / "s.png"),
            "inputs": lambda: plots.plot_inputs(results, out / "i.png"),
            "learning": lambda: plots.plot_learning(learning, out / "l.png"),
        }
        each = {name: _timed(job, rounds) for name, job in figures.items()}
    first = next(iter(results.values()))
    return {
        "joints": first.nv,
        "runs": list(results),
        "duration_s": case["duration"],
        "samples": int(first.n),
        "standard_figures_s": whole,
        "standard_figures_cpu_s": whole_cpu,
        "one_process_s": alone,
        "one_process_cpu_s": alone_cpu,
        "figure_s": {k: v[0] for k, v in each.items()},
        "figure_cpu_s": {k: v[1] for k, v in each.items()},
        "figures_cpu_sum_s": round(sum(v[1] for v in each.values()), 4),
        "files": written,
        "dobac_pin": str(Path(plots.__file__).parents[2]),
    }


def simulate_cases(folder: Path, duration: float) -> dict[str, Path]:
    """Run both cases once; each case's results, pickled, by name."""
    import dobac_pin as dp
    from dobac_pin.studies import defaults_for

    paper = dp.paper_simulation()
    arm = dp.load_arm("ur5")
    ur5 = defaults_for(arm).replace(duration=duration, window=None)
    specs = {"paper_2joint": (paper, None), "ur5_6joint": (ur5, arm)}
    files = {}
    for name, (spec, spec_arm) in specs.items():
        results = dp.run(spec, arm=spec_arm, progress=False).results
        case = {
            "results": dict(results),
            "window": spec.metric_window,
            "paper_mz": (spec.paper or {}).get("Mz"),
            "duration": spec.duration,
        }
        files[name] = folder / f"{name}.pkl"
        files[name].write_bytes(pickle.dumps(case))
    return files


def _in_process(root: Path, case_file: Path, rounds: int) -> dict:
    """:func:`measure` in a fresh process importing the ``dobac_pin`` under ``root``."""
    env = {**os.environ, "PYTHONPATH": str(root)}
    command = [sys.executable, __file__, "--measure", str(case_file), "--rounds", str(rounds)]
    done = subprocess.run(command, env=env, cwd=root, capture_output=True, text=True, check=True)
    return json.loads(done.stdout)


def _median_of(turns: list[dict]) -> dict:
    """The turns' record with each time the median over the turns."""
    out = dict(turns[0])
    for key in SCALARS:
        out[key] = round(statistics.median(t[key] for t in turns), 4)
    for key in ("figure_s", "figure_cpu_s"):
        out[key] = {k: round(statistics.median(t[key][k] for t in turns), 4) for k in out[key]}
    return out


def _ratio(after: dict, before: dict) -> dict:
    ratio = {k: round(after[k] / before[k], 3) for k in SCALARS}
    for key in ("figure_s", "figure_cpu_s"):
        ratio[key] = {k: round(after[key][k] / before[key][k], 3) for k in after[key]}
    return ratio


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=1.0, help="[s] of the UR5 run")
    parser.add_argument("--rounds", type=int, default=3, help="timed rounds per process")
    parser.add_argument("--turns", type=int, default=1, help="fresh processes per case")
    parser.add_argument("--baseline", type=Path, help="another checkout's root, timed in turn")
    parser.add_argument("--json", type=Path, help="also write the JSON here")
    parser.add_argument("--measure", type=Path, help=argparse.SUPPRESS)  # (a turn's process)
    args = parser.parse_args(argv)
    if args.measure is not None:
        print(json.dumps(measure(args.measure, args.rounds)))
        return 0
    roots = {"this": ROOT} | ({"baseline": args.baseline.resolve()} if args.baseline else {})
    load_before = [round(x, 2) for x in os.getloadavg()]
    with tempfile.TemporaryDirectory() as tmp:
        files = simulate_cases(Path(tmp), args.duration)
        turns: dict[str, dict[str, list]] = {r: {c: [] for c in CASES} for r in roots}
        for _ in range(args.turns):
            for case in CASES:
                for name, root in roots.items():  # in turn
                    turns[name][case].append(_in_process(root, files[case], args.rounds))
    measured = {name: {c: _median_of(t) for c, t in cases.items()} for name, cases in turns.items()}
    ur5 = measured["this"]["ur5_6joint"]["standard_figures_s"]
    report = {
        "cases": measured["this"],
        "target_s": TARGET_S,
        "met": ur5 <= TARGET_S,
        "rounds": args.rounds,
        "turns": args.turns,
    }
    if args.baseline:
        report["baseline"] = measured["baseline"]
        report["ratio"] = {c: _ratio(measured["this"][c], measured["baseline"][c]) for c in CASES}
    import matplotlib

    report["machine"] = {
        "cpu": platform.processor() or platform.machine(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "matplotlib": matplotlib.__version__,
        "load_average_before": load_before,
        "load_average_after": [round(x, 2) for x in os.getloadavg()],
    }
    text = json.dumps(report, indent=2)
    print(text)
    if args.json is not None:
        args.json.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
