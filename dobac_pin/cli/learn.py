"""``dobac-pin learn``: the learning study (docs/learning.md).

    dobac-pin learn --robot ARM [--controllers LEARNERS] [--peers NAMES] [--episodes 10]
                    [--transfer REF]... [--seed 0] [--heldout 3] [--out DIR] [--force]
                    [simulate's plant, gains (--config tuned.toml), reference and
                    sensor flags] [--quiet]

Each learning controller (default: every one the registry has) runs ``--episodes``
episodes of the reference on the noise seed ``--seed``, then its trained state, and the
same controller from zero, run each test reference (``--transfer``; default three made
from the trained box) once per held-out seed, beside the peers. Realistic sensing and
10 s runs by default. Writes DIR/learning.json, DIR/learning_curve.png,
DIR/learning_map.png and DIR/report.html; prints the tables. Bad input: one line, exit
status 2, nothing written.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

from ..exceptions import ConfigError
from ..io import output_folder, write_json
from ..sim.metrics import joint_units
from ..studies.learning_study import (
    TrainedBox,
    build_tests,
    check_study,
    default_tests,
    learners_and_peers,
    learning_controllers,
    learning_study,
)
from ..studies.references import REFERENCE_KEYS, ReferenceLimitWarning, ReferenceSpec
from ..studies.toml import load_toml
from ..viz.learned_map import FIGURE as MAP
from ..viz.learned_map import plot_learned_map
from ..viz.learning import FIGURE as CURVE
from ..viz.learning import plot_learning_curve
from ..viz.learning_study import RECORD, summary_text, write_study_page
from .arg_types import case_insensitive, names, number, positive_int
from .options import add_run_options, prepare_run

DURATION = 10.0  # [s] each episode and each test run, unless the flags or TOML say


def add_learn_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "learn",
        help="the learning study: learning curves, and transfer inside and beyond the "
        "trained box against from zero and peers",
        description="Train each learning controller over episodes of the reference, then "
        "run its trained state and the same controller from zero on test references "
        "inside and beyond the trained box (each joint's range of s and s' over the "
        "training reference), on held-out noise seeds, beside non-learning peers. "
        "Writes DIR/learning.json, its figures and DIR/report.html.",
    )
    add_run_options(p)
    for action in p._actions:  # the shared option, with what it means here
        if action.dest == "controllers":
            action.help = (
                "comma-separated learning controllers (default: every one the registry "
                f"has: {', '.join(learning_controllers())})"
            )
    p.add_argument(
        "--peers",
        type=names,
        default=[],
        help="comma-separated non-learning controllers run from zero on each test "
        "reference (default none; e.g. adrc,dob)",
    )
    p.add_argument(
        "--episodes",
        type=positive_int("--episodes"),
        default=10,
        help="the training's episodes (default 10)",
    )
    p.add_argument(
        "--transfer",
        type=transfer_reference,
        action="append",
        default=[],
        metavar="KIND[:KEY=VALUE,...]",
        help="a test reference (repeatable): sine or minjerk with their parameters "
        "(minjerk:amplitude=0.45,segment_time=0.75), or a CSV file; default three "
        "made from the trained box: a sine and a minimum-jerk move at 0.6x its "
        "amplitude inside it, a minimum-jerk move at 1.5x its amplitude and speed beyond",
    )
    p.add_argument(
        "--seed",
        type=number("--seed", integer=True),
        default=0,
        help="the training's noise seed (default 0); the held-out seeds follow it",
    )
    p.add_argument(
        "--heldout",
        type=positive_int("--heldout"),
        default=3,
        help="held-out noise seeds each test reference runs on (default 3)",
    )
    p.add_argument("--out", type=Path, default=None, help="output folder (default out/learn/ROBOT)")
    p.add_argument("--force", action="store_true", help="write into a non-empty --out folder")
    p.set_defaults(func=cmd_learn)
    return p


def transfer_reference(text: str) -> tuple[str, ReferenceSpec]:
    """An argparse type, ``--transfer KIND[:KEY=VALUE,...]`` (or a CSV file): its label
    and reference."""
    kind, _, rest = text.partition(":")
    if kind.lower().endswith(".csv"):
        return text, ReferenceSpec("csv", {"file": text})
    if kind not in ("sine", "minjerk"):
        raise argparse.ArgumentTypeError(
            f"--transfer {text}: must be sine[:KEY=VALUE,...], minjerk[:KEY=VALUE,...] "
            "or a .csv file"
        )
    params: dict = {}
    valid = [k for k in REFERENCE_KEYS[kind] if k != "waypoints"]
    for item in filter(None, rest.split(",")):
        key, eq, value = item.partition("=")
        if not eq or key not in valid:
            raise argparse.ArgumentTypeError(
                f"--transfer {text}: takes KEY=VALUE pairs of {', '.join(valid)}"
            )
        try:
            params[key] = float(value)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"--transfer {text}: {key} must be a number, not {value!r}"
            ) from None
    return text, ReferenceSpec(kind, params)


def _defaults(args) -> None:
    """Realistic sensing and 10 s runs unless the flags or the TOML file say otherwise;
    the noise's seed is ``--seed``."""
    if getattr(args, "sensor_seed", None) is not None:
        raise ConfigError(
            "--sensor-seed",
            args.sensor_seed,
            "learn draws the noise from --seed (and the held-out seeds after it): give --seed",
        )
    if args.seed < 0:
        raise ConfigError("--seed", args.seed, "must be an integer >= 0")
    flags = [f for f in vars(args) if f.startswith("sensor_") and getattr(args, f) is not None]
    toml = load_toml(args.config) if args.config is not None else {}
    if args.sensor is None and not flags and "sensor" not in toml:
        args.sensor = "realistic"
    if args.duration is None and "duration" not in toml.get("simulation", {}):
        args.duration = DURATION


def cmd_learn(args) -> int:
    learners, peers = learners_and_peers(
        case_insensitive(args.controllers or learning_controllers()), case_insensitive(args.peers)
    )
    args.controllers = learners + peers  # the specification binds what runs
    _defaults(args)
    arm, spec, _ = prepare_run(args)
    # the test references built and the study's work checked before any folder is made
    tests = dict(args.transfer) or default_tests(
        TrainedBox.of(spec.build_reference(arm), spec.duration), arm
    )
    with warnings.catch_warnings():  # (the study warns of a reference's limits, once)
        warnings.simplefilter("ignore", ReferenceLimitWarning)
        build_tests(spec, arm, tests)
    check_study(spec, len(learners), len(peers), len(tests), args.episodes, args.heldout, learners)
    out = args.out or Path("out") / "learn" / Path(arm.name).name
    say = None if args.quiet else (lambda line: print(line, file=sys.stderr))
    with output_folder(out, args.force) as folder:
        study = learning_study(
            spec,
            arm,
            learners,
            tests,
            peers,
            episodes=args.episodes,
            seed=args.seed,
            heldout=args.heldout,
            progress=say,
        )
        record = study.record
        write_json(folder / RECORD, record)
        curves = {name: rec["curve"] for name, rec in record["learners"].items()}
        ratios = {name: rec["final_over_best"] for name, rec in record["learners"].items()}
        figures = [
            plot_learning_curve(
                curves,
                folder / CURVE,
                title=f"{arm.name}: learning over {args.episodes} episodes",
                unit=" or ".join(sorted(set(joint_units(arm)))),
                ratios=ratios,
            )
        ]
        maps = {n: pair for n, pair in study.maps.items() if not pair[-1].diverged}
        if maps:
            figures.append(
                plot_learned_map(
                    maps if args.episodes > 1 else {n: p[-1:] for n, p in maps.items()},
                    folder / MAP,
                    window=spec.metric_window,
                    title=f"{arm.name}: what the actor learned over the training",
                    episodes={n: (1, args.episodes) for n in maps}
                    if args.episodes > 1
                    else {n: (1,) for n in maps},
                )
            )
        page = write_study_page(folder, record, figures)
    print(summary_text(record))
    print(f"wrote {out / RECORD}, {len(figures)} figures, {page}")
    return 0
