"""``dobac-pin paper simulation | payload``: the paper's two studies, as installed.

- ``simulation``: Sec. 4.1 (Figs. 2-6). The 2-DOF horizontal arm with viscous friction
  diag(5.3, 1.1) v and disturbance [3 sin t, 0.2 sin t] N m, tracking
  yr = [0.6, 0.8] sin(3.14 t) (1 - exp(-t)) rad, under Controller 1 (DOBAC),
  Controller 2 (actor-critic without the observer), ``pd`` and ``oracle``, all with the
  paper's gains (:func:`dobac_pin.paper_simulation`).
- ``payload``: Sec. 4.2 (Figs. 8-14). The single-link rig (Jr = 0.3 kg m^2, a 0.5 kg,
  0.5 m link in a vertical plane) with friction, a disturbance and a tip payload of 0,
  0.5 and 1 kg, none of them in the controller's nominal model, under the same four
  controllers with the paper's Sec. 4.2 gains (:func:`dobac_pin.paper_payload`),
  tracking 10 [1 - cos(3.14 t)] [1 - exp(-t)] degrees.

Each prints Mz, mu and sigma over the last 20 s of 40 s beside the paper's numbers and
writes into ``--out``: ``metrics.json``, one ``.npz`` per run, PNG figures and
``report.html`` (and with ``--html DIR`` one offline playback per run). The scripts
``scenarios/paper_simulation.py`` and ``scenarios/paper_payload.py`` call these commands.
"""

from __future__ import annotations

from functools import partial
from pathlib import Path

from .._validation import check_new, check_paths
from ..io import output_folder, write_json
from ..model.arm import Arm
from ..plant.engines import engine_record
from ..sim.result import SimulationResult
from ..studies.presets import paper_payload, paper_simulation
from ..studies.runner import run
from ..studies.spec import RunSpec
from ..viz.outputs import write_run_outputs
from ..viz.tables import fmt_vector, metrics_table
from .options import add_record_option, check_record_every
from .play import check_playback_files
from .scenario import add_scenario_options, check_scenario_args, show

PAYLOADS = (0.0, 0.5, 1.0)  # [kg], the paper's Sec. 4.2
PAPER_DURATION = 40.0  # [s]


def add_paper_parser(subparsers) -> None:
    paper = subparsers.add_parser(
        "paper",
        help="reproduce the paper's studies (Sec. 4.1 simulation, Sec. 4.2 payload)",
        description="Reproduce a study of Liang et al. (2023): print its indices beside the "
        "paper's and write metrics.json, one .npz per run, figures and report.html.",
    )
    studies = paper.add_subparsers(dest="study", metavar="STUDY", required=True)
    for name, help_, func in (
        ("simulation", "Sec. 4.1: the 2-DOF arm, Figs. 2-6", cmd_paper_simulation),
        (
            "payload",
            "Sec. 4.2: the single-link rig with 0, 0.5, 1 kg payloads, Figs. 8-14",
            cmd_paper_payload,
        ),
    ):
        study = studies.add_parser(name, help=help_, description=help_)
        add_scenario_options(study, f"out/paper_{name}", PAPER_DURATION, html=True)
        add_record_option(study)
        study.set_defaults(func=func)


def _prepare(args, arm: Arm, specs: list[RunSpec], runs: list[str]) -> None:
    """After :func:`~.scenario.check_scenario_args` (--duration, --out), what else a
    study's command line decides, checked before the first tick: each run's size (memory,
    work), --record-every against the run, the --html playback page of ``runs``; then,
    the --out folder is made after, by :func:`~dobac_pin.io.output_folder` (nothing is
    left behind by a refusal, nor by a run that fails or is stopped)."""
    for spec in specs:
        spec.check_size(arm)
        check_record_every(args.record_every, spec)
    check_playback_files(args.html, runs, arm, specs[0])
    outputs = [("--out", args.out / name, name) for name in ("metrics.json", "report.html")]
    if args.html:
        from ..viz.playback import playback_path

        role = f"the playback of {', '.join(runs)}"
        outputs.append(("--html", playback_path(args.html, runs), role))
    check_paths(outputs)  # no playback over the study's own files (--html OUT/report.html)
    check_new(outputs, "--html", args.force)


def _finish(
    args, arm, results: dict[str, SimulationResult], figures: list[Path], n_runs: int
) -> None:
    """Playbacks, the report (:func:`~dobac_pin.viz.outputs.write_run_outputs`), the
    summary line and the figures on screen."""
    written = write_run_outputs(args.out, results, arm, playback=args.html or None)
    print(
        f"\nwrote {args.out}/metrics.json, {n_runs} .npz files, {len(figures)} figures, "
        + (f"the playback {written.playback}, " if written.playback else "")
        + f"{written.report}"
    )
    if not args.no_show:
        show(figures)


def cmd_paper_simulation(args) -> int:
    """Sec. 4.1: Controllers 1 and 2, pd and oracle on the 2-DOF arm."""
    check_scenario_args(args)
    study = paper_simulation().with_duration(args.duration)
    window = study.metric_window  # the paper's last 20 s (of 40 s), or the second half
    arm = study.load_arm()
    _prepare(args, arm, [study], list(study.controllers))
    with output_folder(args.out, args.force):
        return _paper_simulation(args, study, arm, window)


def _paper_simulation(args, study: RunSpec, arm: Arm, window: float) -> int:
    from ..viz import plots  # (matplotlib: imported when drawing)

    outcome = run(
        study, arm=arm, out_dir=args.out, progress=not args.quiet, save_every=args.record_every
    )
    results, runs = outcome.results, outcome.records
    write_json(
        args.out / "metrics.json",
        {
            "scenario": "paper_simulation",
            "window_s": window,
            "duration_s": args.duration,
            "dt_s": study.law.dt,
            "runs": runs,
            "paper": study.paper,
            "engine": engine_record(config=study.plant),
            "warnings": outcome.warnings,
        },
    )

    c12 = {k: results[k] for k in ("controller1", "controller2")}
    figures = plots.draw(
        [
            partial(
                plots.plot_tracking,
                results["controller1"],
                args.out / "tracking.png",
                "Tracking under Controller 1 (cf. paper Fig. 2)",
            ),
            partial(
                plots.plot_errors,
                c12,
                args.out / "errors.png",
                "Tracking errors (cf. paper Fig. 3)",
                window=window,
                paper_mz=study.paper["Mz"],
            ),
            partial(
                plots.plot_estimates,
                c12,
                args.out / "estimate.png",
                "Compound estimate against the true f + d (cf. paper Figs. 4-5)",
            ),
            partial(
                plots.plot_inputs, c12, args.out / "inputs.png", "Control inputs (cf. paper Fig. 6)"
            ),
            partial(plots.plot_learning, c12, args.out / "learning.png"),
        ]
    )
    print(f"\nPaper simulation, Sec. 4.1: indices of |z1| over the last {window:g} s")
    print(metrics_table(runs, paper=study.paper["Mz"]))
    print("\ncompound estimate, relative RMS error over the window:")
    for name in ("controller1", "controller2"):
        print(f"  {name}: {fmt_vector(runs[name]['estimate_rel_rms'], '.3f')}")
    _finish(args, arm, results, figures, len(runs))
    return 0


def paper_growth(table) -> list[float | None]:
    """The paper's Mz growth (Sec. 4.2: "+1.6 %" as 0.016, "x2" as 2.0) as factors of Mz at
    0 kg, one per payload of PAYLOADS (1 at 0 kg, None where the paper gives none)."""
    factors: list[float | None] = [1.0]
    for mp in PAYLOADS[1:]:
        v = table.get(f"{mp:.1f}", table.get(f"{mp:g}"))
        factors.append(None if v is None else (1.0 + v if v < 1 else float(v)))
    return factors


def run_name(controller: str, payload: float) -> str:
    """The name of a payload-study run: ``controller1_mp0.5``."""
    return f"{controller}_mp{payload:g}"


def cmd_paper_payload(args) -> int:
    """Sec. 4.2: the four controllers on the single-link rig, each payload in turn."""
    check_scenario_args(args)
    study = paper_payload()
    window = study.with_duration(args.duration).metric_window
    arm = study.load_arm()
    specs = {mp: paper_payload(mp).with_duration(args.duration) for mp in PAYLOADS}
    _prepare(
        args,
        arm,
        list(specs.values()),
        [run_name(n, mp) for mp in PAYLOADS for n in study.controllers],
    )
    with output_folder(args.out, args.force):
        return _paper_payload(args, study, specs, arm, window)


def _paper_payload(
    args, study: RunSpec, specs: dict[float, RunSpec], arm: Arm, window: float
) -> int:
    from ..viz import plots  # (matplotlib: imported when drawing)

    results: dict[str, SimulationResult] = {}
    runs: dict[str, dict] = {}
    caught: list[dict] = []
    for mp, spec in specs.items():
        outcome = run(
            spec,
            arm=arm,
            out_dir=args.out,
            suffix=f"_mp{mp:g}",
            progress=not args.quiet,
            save_every=args.record_every,
        )
        caught += outcome.warnings
        for name, result in outcome.results.items():
            results[run_name(name, mp)] = result
            runs[run_name(name, mp)] = {
                **outcome.records[name],
                "controller": name,
                "payload_kg": mp,
            }
    write_json(
        args.out / "metrics.json",
        {
            "scenario": "paper_payload",
            "window_s": window,
            "duration_s": args.duration,
            "dt_s": study.law.dt,
            "reference_unit": "deg (10 [1 - cos(3.14 t)] [1 - exp(-t)])",
            "runs": runs,
            "paper": study.paper,
            "engine": engine_record(config=study.plant),
            "warnings": caught,
        },
    )

    figures = [
        plots.plot_errors(
            {n: results[run_name(n, mp)] for n in ("controller1", "controller2")},
            args.out / f"errors_mp{mp:g}.png",
            f"Tracking errors, payload {mp:g} kg (cf. paper Figs. 8, 10, 12)",
            window=window,
        )
        for mp in PAYLOADS
    ]
    figures.append(
        plots.plot_estimates(
            {f"payload {mp:g} kg": results[run_name("controller1", mp)] for mp in PAYLOADS},
            args.out / "estimate.png",
            "Controller 1: compound estimate against the true f + d (cf. Figs. 9, 11, 13)",
            window=min(5.0, window),
            truth_per_run=True,
        )
    )
    mz = {
        n: [runs[run_name(n, mp)]["Mz"][0] for mp in PAYLOADS]
        for n in ("controller1", "controller2", "pd")
    }
    growth = {
        name: paper_growth(study.paper["Mz_growth"][name])
        for name in ("controller1", "controller2")
    }
    figures.append(
        plots.plot_index_vs_payload(
            PAYLOADS,
            mz,
            args.out / "mz_vs_payload.png",
            "Mz against payload (cf. paper Fig. 14)",
            paper_growth=growth,
        )
    )
    print(f"\nPayload study, Sec. 4.2: indices of |z1| over the last {window:g} s [rad]")
    print(metrics_table(runs))
    print("\nMz growth from 0 kg, as a factor of Mz at 0 kg (ours, paper):")
    for name, factors in growth.items():
        m0 = mz[name][0]
        cells = [
            f"{mp:g} kg: x{m / m0:.3f}" + ("" if g is None else f" (paper x{g:.3f})")
            for mp, m, g in zip(PAYLOADS[1:], mz[name][1:], factors[1:], strict=True)
        ]
        print(f"  {name}: " + "   ".join(cells))
    _finish(args, arm, results, figures, len(runs))
    return 0
