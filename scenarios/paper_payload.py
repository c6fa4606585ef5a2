"""Reproduce the single-link payload study of Liang et al. (2023), Sec. 4.2 (Figs. 8-14).

The single-link rig (urdf/single_link.urdf: Jr = 0.3 kg m^2, a 0.5 kg, 0.5 m link moving
in a vertical plane) with friction and a disturbance torque the controller does not
know, and a point payload of 0, 0.5 and 1 kg at the link tip that the controller's
nominal model does not include either. Each payload is run under Controller 1 (DOBAC),
Controller 2 (no observer), `pd` and `oracle` with the paper's Sec. 4.2 gains, tracking
10 [1 - cos(3.14 t)] [1 - exp(-t)] degrees; indices over the last 20 s of 40 s.
Writes into --out: metrics.json, one .npz per run, and PNG figures.

    python scenarios/paper_payload.py --out out/paper_payload
"""

from __future__ import annotations

import sys

import dobac_pin as dp
from dobac_pin.cli.scenario import parse_scenario_args, scenario_parser, show
from dobac_pin.io import write_json
from dobac_pin.viz import plots
from dobac_pin.viz.playback import write_html_runs
from dobac_pin.viz.report import write_report
from dobac_pin.viz.tables import metrics_table

PAYLOADS = (0.0, 0.5, 1.0)  # [kg]


def run_name(controller: str, payload: float) -> str:
    return f"{controller}_mp{payload:g}"


def main(argv: list[str] | None = None) -> int:
    parser = scenario_parser(__doc__, "out/paper_payload", 40.0, html=True)
    args = parse_scenario_args(parser, argv)
    window = dp.paper_payload().with_duration(args.duration).metric_window

    results: dict[tuple[str, float], dp.SimulationResult] = {}
    runs: dict[str, dict] = {}
    caught: list[dict] = []
    arm = dp.paper_payload().load_arm()
    for mp in PAYLOADS:
        study = dp.paper_payload(mp).with_duration(args.duration)
        outcome = dp.run(study, arm=arm, out_dir=args.out, suffix=f"_mp{mp:g}",
                         progress=not args.quiet)  # fmt: skip
        caught += outcome.warnings
        for name, result in outcome.results.items():
            key = run_name(name, mp)
            results[name, mp] = result
            runs[key] = {**outcome.records[name], "controller": name, "payload_kg": mp}
    study = dp.paper_payload()
    write_json(args.out / "metrics.json", {
        "scenario": "paper_payload", "window_s": window, "duration_s": args.duration,
        "dt_s": study.controller.dt, "reference_unit": "deg (10 [1 - cos(3.14 t)] [1 - exp(-t)])",
        "runs": runs, "paper": study.paper, "warnings": caught,
    })  # fmt: skip

    figures = []
    for mp in PAYLOADS:
        c12 = {n: results[n, mp] for n in ("controller1", "controller2")}
        figures.append(plots.plot_errors(
            c12, args.out / f"errors_mp{mp:g}.png",
            f"Tracking errors, payload {mp:g} kg (cf. paper Figs. 8, 10, 12)", window=window,
        ))  # fmt: skip
    figures.append(plots.plot_estimates(
        {f"payload {mp:g} kg": results["controller1", mp] for mp in PAYLOADS},
        args.out / "estimate.png",
        "Controller 1: compound estimate against the true f + d (cf. Figs. 9, 11, 13)",
        window=min(5.0, window), truth_per_run=True,
    ))  # fmt: skip
    mz = {
        n: [runs[run_name(n, mp)]["Mz"][0] for mp in PAYLOADS]
        for n in ("controller1", "controller2", "pd")
    }
    figures.append(plots.plot_index_vs_payload(
        PAYLOADS, mz, args.out / "mz_vs_payload.png", "Mz against payload (cf. paper Fig. 14)"
    ))  # fmt: skip

    playbacks = (
        write_html_runs({run_name(n, mp): r for (n, mp), r in results.items()}, arm, args.html)
        if args.html else {}
    )  # fmt: skip
    report = write_report(args.out, playbacks=playbacks.values())
    print(f"\nPayload study, Sec. 4.2: indices of |z1| over the last {window:g} s [rad]")
    print(metrics_table(runs))
    print("\nMz growth from 0 kg (ours | paper):")
    paper = study.paper["Mz_growth"]
    for name in ("controller1", "controller2"):
        m0 = mz[name][0]
        ours = "  ".join(
            f"{mp:g} kg: x{m / m0:.3f}" for mp, m in zip(PAYLOADS[1:], mz[name][1:], strict=True)
        )
        ref = "  ".join(
            f"{k} kg: " + (f"+{v:.1%}" if v < 1 else f"x{v:g}") for k, v in paper[name].items()
        )
        print(f"  {name}: {ours}   | {ref}")
    print(f"\nwrote {args.out}/metrics.json, {len(runs)} .npz files, {len(figures)} figures, "
          f"{len(playbacks)} playbacks, {report}")  # fmt: skip
    if not args.no_show:
        show(figures)
    return 0


if __name__ == "__main__":
    sys.exit(main())
