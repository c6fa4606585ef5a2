"""Reproduce the simulation study of Liang et al. (2023), Sec. 4.1 (Figs. 2-6).

The 2-DOF horizontal arm (urdf/two_link_planar.urdf) with viscous friction
diag(5.3, 1.1) v and disturbance [3 sin t, 0.2 sin t] N m, tracking
yr = [0.6, 0.8] sin(3.14 t) (1 - exp(-t)) rad, under Controller 1 (DOBAC),
Controller 2 (actor-critic without the observer), and the `pd` and `oracle`
baselines, all with the paper's gains (dobac_pin.paper_simulation()). Prints Mz, mu and
sigma over the last 20 s beside the paper's Mz and writes into --out:
metrics.json, one .npz per run, and PNG figures.

    python scenarios/paper_simulation.py --out out/paper_simulation
"""

from __future__ import annotations

import sys

import dobac_pin as dp
from dobac_pin.cli.scenario import parse_scenario_args, scenario_parser, show
from dobac_pin.io import write_json
from dobac_pin.viz import plots
from dobac_pin.viz.playback import write_html_runs
from dobac_pin.viz.report import write_report
from dobac_pin.viz.tables import fmt_vector, metrics_table


def main(argv: list[str] | None = None) -> int:
    parser = scenario_parser(__doc__, "out/paper_simulation", 40.0, html=True)
    args = parse_scenario_args(parser, argv)
    # Controllers 1 and 2, pd and oracle; the paper's last 20 s (of 40 s) where they fit
    study = dp.paper_simulation().with_duration(args.duration)
    window = study.metric_window
    arm = study.load_arm()
    outcome = dp.run(study, arm=arm, out_dir=args.out, progress=not args.quiet)
    results, runs = outcome.results, outcome.records
    metrics = {
        "scenario": "paper_simulation", "window_s": window, "duration_s": args.duration,
        "dt_s": study.controller.dt, "runs": runs, "paper": study.paper,
        "warnings": outcome.warnings,
    }  # fmt: skip
    write_json(args.out / "metrics.json", metrics)

    c12 = {k: results[k] for k in ("controller1", "controller2")}
    figures = [
        plots.plot_tracking(results["controller1"], args.out / "tracking.png",
                            "Tracking under Controller 1 (cf. paper Fig. 2)"),
        plots.plot_errors(c12, args.out / "errors.png", "Tracking errors (cf. paper Fig. 3)",
                          window=window, paper_mz=study.paper["Mz"]),
        plots.plot_estimates(c12, args.out / "estimate.png",
                             "Compound estimate against the true f + d (cf. paper Figs. 4-5)"),
        plots.plot_inputs(c12, args.out / "inputs.png", "Control inputs (cf. paper Fig. 6)"),
        plots.plot_learning(c12, args.out / "learning.png"),
    ]  # fmt: skip

    playbacks = write_html_runs(results, arm, args.html) if args.html else {}
    report = write_report(args.out, playbacks=playbacks.values())
    print(f"\nPaper simulation, Sec. 4.1: indices of |z1| over the last {window:g} s")
    print(metrics_table(runs, paper=study.paper["Mz"]))
    print("\ncompound estimate, relative RMS error over the window:")
    for name in ("controller1", "controller2"):
        print(f"  {name}: {fmt_vector(runs[name]['estimate_rel_rms'], '.3f')}")
    print(f"\nwrote {args.out}/metrics.json, {len(runs)} .npz files, {len(figures)} figures, "
          f"{len(playbacks)} playbacks, {report}")  # fmt: skip
    if not args.no_show:
        show(figures)
    return 0


if __name__ == "__main__":
    sys.exit(main())
