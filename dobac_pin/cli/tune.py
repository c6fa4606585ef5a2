"""``dobac-pin tune``: every controller at its best under one roughness budget (Optuna).

    dobac-pin tune --robot ARM [--controllers all|a,b] [--budget 3] [--trials 60]
                   [--episodes K] [--duration S] [--seed S] [--heldout N] [--workers N]
                   [--out DIR] [--storage URL] [--executor process|dask|ADDRESS]
                   [simulate's plant, reference and sensor flags] [--quiet] [--no-show]

Realistic sensing by default (``SensorConfig.realistic()``; ``--sensor ideal`` for the
true state, the sensor flags to change the preset). One study per controller, kept in
DIR/study.journal (or at ``--storage``): the same command again continues it, a larger
``--trials`` adds trials. Writes DIR/tuning.json, DIR/tuned.toml (for ``simulate
--config``, ``sweep --config`` and ``arena --gains``), three figures and DIR/report.html
(docs/tuning.md). Bad input, or a study in DIR tuned under other settings: one line,
exit status 2, the study left as it is.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..exceptions import ConfigError
from ..studies.sweep import WORKERS_PER_CORE
from ..studies.toml import load_toml
from ..studies.tuning import TUNED, TUNING, controller_list, tune
from ..studies.tuning.space import BASELINE
from .arg_types import number, positive_float, positive_int
from .common import check_workers, executor_kind, make_executor
from .options import add_run_options, prepare_run
from .scenario import show

DURATION = 10.0  # [s] each trial's run (the metrics over its second half)


def add_tune_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "tune",
        help="tune each controller's gains under one roughness budget (Optuna), resumable",
        description="One constrained Optuna study per controller: the least worst-joint "
        "Mz with the torque's roughness at most BUDGET x pd's, under realistic "
        "sensing by default; the best validated on held-out noise seeds and a second "
        "reference. Writes DIR/tuning.json, DIR/tuned.toml and DIR/report.html.",
    )
    add_run_options(p)
    for action in p._actions:  # the shared option, with what it means here
        if action.dest == "controllers":
            action.help = (
                "comma-separated controller names, or all (the default): every "
                "registered controller but the oracle"
            )
    p.set_defaults(func=cmd_tune)
    p.add_argument(
        "--budget",
        type=positive_float("--budget"),
        default=3.0,
        help="the roughness ratio allowed: the worst joint's roughness over pd's (default 3)",
    )
    p.add_argument(
        "--trials",
        type=positive_int("--trials"),
        default=60,
        help="trials each study holds when done (default 60; a resumed study runs the rest)",
    )
    p.add_argument(
        "--episodes",
        type=positive_int("--episodes"),
        default=1,
        help="a learning controller is judged at its K-th episode (default 1)",
    )
    p.add_argument(
        "--seed",
        type=number("--seed", integer=True),
        default=0,
        help="the tuning's noise seed and the sampler's (default 0); the held-out seeds follow it",
    )
    p.add_argument(
        "--heldout",
        type=positive_int("--heldout"),
        default=3,
        help="held-out noise seeds the best is validated on (default 3)",
    )
    p.add_argument(
        "--workers",
        type=positive_int("--workers"),
        default=None,
        help=f"trials run side by side (default: the cores; at most {WORKERS_PER_CORE} per core)",
    )
    p.add_argument("--out", type=Path, default=None, help="output folder (default out/tune/ROBOT)")
    p.add_argument(
        "--storage",
        default=None,
        metavar="URL",
        help="an Optuna RDB URL (sqlite:///tune.db, postgresql://user@host/db) for the "
        "studies instead of DIR/study.journal: several machines share them",
    )
    p.add_argument(
        "--executor",
        type=executor_kind,
        default="process",
        help="process (default: forked workers), dask (a local Dask cluster) or a "
        "scheduler address",
    )
    p.add_argument("--no-show", action="store_true", help="do not open the figures")
    return p


def _defaults(args) -> None:
    """Realistic sensing and 10 s runs unless the command line or the TOML file says
    otherwise."""
    flags = [f for f in vars(args) if f.startswith("sensor_") and getattr(args, f) is not None]
    if getattr(args, "sensor_seed", None) is not None:
        raise ConfigError(
            "--sensor-seed",
            args.sensor_seed,
            "tune draws the noise from --seed (and the held-out seeds after it): give --seed",
        )
    toml = load_toml(args.config) if args.config is not None else {}
    if args.sensor is None and not flags and "sensor" not in toml:
        args.sensor = "realistic"
    if args.duration is None and "duration" not in toml.get("simulation", {}):
        args.duration = DURATION


def cmd_tune(args) -> int:
    from ..viz.tuning import summary_text, write_tuning_outputs  # (matplotlib: when drawing)

    check_workers(args)
    if args.seed < 0:
        raise ConfigError("--seed", args.seed, "must be an integer >= 0")
    names = controller_list(args.controllers)  # checked before the arm is loaded
    args.controllers = None
    _defaults(args)
    arm, spec, _ = prepare_run(args)
    out: Path = args.out or Path("out") / "tune" / Path(arm.name).name
    if out.exists() and not out.is_dir():
        raise ConfigError("--out", str(out), "is a file, not a folder")
    executor, closers = make_executor(args.executor, args.workers)
    try:
        record = tune(
            spec.replace(controllers=(BASELINE,)),
            names,
            arm=arm,
            out=out,
            budget=args.budget,
            trials=args.trials,
            episodes=args.episodes,
            seed=args.seed,
            heldout=args.heldout,
            workers=args.workers,
            storage=args.storage,
            executor=executor,
            progress=not args.quiet,
        )
    finally:
        for closer in closers:
            closer.close()
    drawn = write_tuning_outputs(out, record)
    print(summary_text(record))
    print(
        f"wrote {out / TUNING}, {out / TUNED}, {len(drawn) - 1} figures, {drawn[-1]}; "
        f"studies in {record['storage']}"
    )
    if not args.no_show:
        show(drawn[:-1])
    return 0
