"""``dobac-pin simulate``: run controllers on an arm, write metrics, results, figures, report."""

from __future__ import annotations

import dataclasses
import sys
import warnings
from pathlib import Path

from .._validation import PathRole, check_new, check_paths, check_writable
from ..control.gains import gain_values
from ..exceptions import one_line
from ..io import output_folder
from ..plant.engines import engine_record
from ..studies.episodes import state_paths
from ..studies.references import check_reference_limits
from ..studies.runner import DivergenceWarning, run, run_file, warning_records
from ..viz.outputs import METRICS
from ..viz.tables import metrics_table
from .common import PROG
from .gain_options import check_gains_run
from .learning import add_learning_options, learning_from_args, report_learning
from .options import add_record_option, add_run_options, prepare_run
from .paths import run_inputs
from .play import (
    add_playback_options,
    arm_meta,
    check_simulate_outputs,
    live_session,
    write_outputs,
)


def add_simulate_parser(subparsers) -> None:
    sim = subparsers.add_parser(
        "simulate",
        help="run controllers on an arm and write metrics and results",
        description="Run each controller on the arm, print Mz/mu/sigma per joint, write "
        "DIR/metrics.json and one .npz per run.",
    )
    add_run_options(sim)
    sim.add_argument("--out", type=Path, help="output folder (default out/ROBOT)")
    sim.add_argument("--force", action="store_true", help="write into a non-empty --out folder")
    add_record_option(sim)
    add_learning_options(sim)
    add_playback_options(sim)
    sim.set_defaults(func=cmd_simulate)


def simulate_outputs(args, spec, out: Path) -> list[PathRole]:
    """Every file ``simulate`` writes, by the option that places it and what it is: into
    ``out`` the metrics, each run's result, the figures and the report; the ``--html``
    playback wherever it goes; the ``--save-state`` files."""
    from ..viz.learned_map import FIGURE as MAP
    from ..viz.learning import FIGURE
    from ..viz.playback import playback_path
    from ..viz.plots import STANDARD_FIGURES
    from ..viz.report import REPORT

    names = list(spec.controllers)
    writes = [
        ("--out", out / name, name) for name in (METRICS, REPORT, FIGURE, MAP, *STANDARD_FIGURES)
    ]
    writes += [("--out", out / run_file(n), f"the result of {n}") for n in names]
    html = getattr(args, "html", None)
    if html is not None:
        role = f"the playback of {', '.join(names)}"
        writes.append(("--html", playback_path(Path(html), names), role))
    save = getattr(args, "save_state", None)
    if save is not None:
        paths = state_paths(save, names)
        writes += [("--save-state", p, f"the learned state of {n}") for n, p in paths.items()]
    return writes


def cmd_simulate(args) -> int:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", UserWarning)
        bound = prepare_run(args)
        arm, spec, reference = bound
        check_gains_run(args.gain, spec.controllers)
        check_reference_limits(arm, reference, spec.duration)
    for w in caught:
        print(f"{PROG}: warning: {one_line(w.message)}", file=sys.stderr)
    out_path = args.out or Path("out") / Path(arm.name).name
    check_writable("--out", out_path, folder=True)
    writes = simulate_outputs(args, spec, out_path)
    check_paths(writes, run_inputs(args, arm, spec))  # each off the inputs and the others
    check_new(writes, "--html", args.force)
    check_simulate_outputs(args, arm, spec)
    learning = learning_from_args(args, spec, arm, reference)
    states = learning.save.values() if learning is not None else ()  # outputs outside --out
    with output_folder(out_path, args.force, files=states, label="learned-state") as out:
        window = spec.metric_window
        # A live viewer follows the runs in this process; without one they run side by side.
        watched = bool(getattr(args, "meshcat", False) or getattr(args, "zmq_url", None))
        with live_session(args, arm) as live, warnings.catch_warnings(record=True) as during:
            warnings.simplefilter("always", UserWarning)  # a Meshcat server with --meshcat
            outcome = run(
                bound,
                out_dir=out,
                progress=not args.quiet,
                meta=arm_meta(args),
                monitor=(lambda name: live.monitor(reference)) if watched else None,
                save_every=args.record_every,
                learning=learning,
            )
        runs = outcome.records
        notes = warning_records(caught) + outcome.warnings
        metrics = {
            "robot": arm.name,
            "window_s": window,
            "duration_s": spec.duration,
            "dt_s": spec.law.dt,
            "law": dataclasses.asdict(spec.law),
            # each run's gains by name, as --gain and [gains.NAME] take them
            "gains": {n: gain_values(spec.gains_for(n, arm)) for n in outcome.results},
            "sensor": spec.sensor and spec.sensor.record(),
            "model_error": spec.model_error and spec.model_error.record(),
            "engine": _engine(spec, outcome.results),
            "runs": runs,
            "warnings": notes,
        }
        good = {k: v for k, v in runs.items() if "Mz" in v}
        if good:
            print(f"\n{arm.name}: indices of |z1| over the last {window:g} s")
            print(metrics_table(good, joints=arm.joint_names))
        if learning is not None:
            from ..viz.learning import learning_curves

            report_learning(learning_curves(runs), learning, arm, out, outcome.results, window)
        for w in during:  # the runs' warnings (a divergence is printed as the error below)
            if not issubclass(w.category, DivergenceWarning):
                print(f"{PROG}: warning: {one_line(w.message)}", file=sys.stderr)
        for name, error in outcome.failed.items():
            print(f"{PROG}: {name}: {one_line(error)}", file=sys.stderr)
        results = {k: r for k, r in outcome.results.items() if not r.diverged}

        def figures() -> list[Path]:
            from ..viz.plots import standard_figures  # (matplotlib: imported when drawing)

            paper_mz = (spec.paper or {}).get("Mz")
            return standard_figures(results, out, window=window, paper_mz=paper_mz)

        write_outputs(args, arm, results, out, metrics, figures if results else None)
        print(f"wrote {out}/metrics.json and {len(runs)} .npz files")
        for rec in runs.values():
            if rec.get("state_file"):
                print(f"wrote {rec['state_file']} (the learned state of {rec['controller']})")
        return 1 if outcome.failed else 0


def _engine(spec, results) -> dict:
    """metrics.json's engine record (which engine, integrator and MuJoCo model integrated
    the true plant), with an MJCF plant's measured gap from the runs' meta."""
    gaps = [r.meta["mujoco_model_gap"] for r in results.values() if "mujoco_model_gap" in r.meta]
    return engine_record(
        spec.engine,
        spec.mujoco_integrator,
        spec.plant,
        spec.mujoco_model,
        gaps[0] if gaps else None,
    )
