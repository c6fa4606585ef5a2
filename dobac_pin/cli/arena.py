"""``dobac-pin arena``: every controller on four arms under three conditions, one tuning rule.

    dobac-pin arena [--duration S] [--out DIR] [--arms a,b] [--controllers c,d]
                    [--conditions ideal,realistic,realistic_mismatch] [--workers N]
                    [--executor process|dask|ADDRESS] [--no-encoder]
                    [--encoder-controller NAME] [--force] [--quiet] [--no-show]

The cells (:mod:`dobac_pin.studies.arena`: controllers {pd, ctc, mob, adrc, dob, dobac,
dobac_model, oracle} x arms {two_link_planar, single_link, ur5, panda} x conditions
{ideal, realistic, realistic_mismatch}, and the encoder study) run as one sweep, streamed to
DIR/arena.jsonl: the same command again skips the cells already there (after Ctrl-C, or
to add arms or controllers), ``--force`` starts over. Then DIR gets arena.md (the table
in Markdown), arena.csv (a row per cell), arena_heatmap.png, encoder.png and report.html.

A cell that diverged is a result (its error is in the table); a cell that failed
otherwise makes the exit status 1. The folder is not the all-or-nothing one of the other
commands: arena.jsonl keeps what finished when a run is stopped, so that it resumes;
only the files written from it at the end are removed if writing them fails.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .._validation import check_paths
from ..control.gains import flatten
from ..control.registry import canonical_name
from ..exceptions import ConfigError, ModelError
from ..io import output_folder, prepare_out_dir, write_atomic
from ..plant.engines import engine_record, engine_text
from ..studies.arena import (
    ARENA_DURATION,
    ARMS,
    CONDITIONS,
    ENCODER_CONTROLLER,
    arena_arm,
    arena_cells,
    arena_point,
    arm_spec,
    encoder_cells,
    stamped,
)
from ..studies.arena_table import assemble, encoder_series
from ..studies.bound import check_engine_plant
from ..studies.spec import check_controller_names
from ..studies.sweep import WORKERS_PER_CORE, cores, sweep
from ..studies.toml import load_toml
from ..studies.tuning.ranking import BUDGETS, arm_folder, ranking, tune_arena
from .arg_types import names, positive_float, positive_int
from .common import check_workers, executor_kind, make_executor
from .options import add_engine_options, engine_changes
from .scenario import add_scenario_options, check_scenario_args, show

RECORDS = "arena.jsonl"
IDENTITY = "dobac-pin arena"  # every record's tag: a sweep file of another kind is refused
OUTPUTS = ("arena.md", "arena.csv", "arena_heatmap.png", "encoder.png", "report.html")


def add_arena_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "arena",
        help="every controller on four arms, ideal and realistic sensing, a wrong model",
        description="The controller arena: pd, ctc, mob, adrc, dob, dobac, dobac_model and "
        "oracle on the paper's 2-DOF arm, the 1-DOF rig with 1 kg, UR5 and Panda, "
        "under ideal sensing, realistic sensing, and realistic sensing with 1 kg at "
        "the tool and a 20 % inertial error; and the encoder study. Resumable.",
    )
    add_scenario_options(p, "out/arena", ARENA_DURATION, html=False)
    p.add_argument(
        "--arms",
        type=names,
        default=None,
        help=f"comma-separated robot names or URDF paths (default: {', '.join(ARMS)}); "
        "an arm outside these gets the specification derived from its model",
    )
    p.add_argument(
        "--controllers",
        type=names,
        default=None,
        help="comma-separated controller names (default: pd, ctc, mob, adrc, dob, "
        "dobac, dobac_model, oracle)",
    )
    p.add_argument(
        "--conditions",
        type=names,
        default=None,
        help=f"comma-separated, of {', '.join(CONDITIONS)} (default: all)",
    )
    p.add_argument(
        "--workers",
        type=positive_int("--workers"),
        default=None,
        help=f"worker processes (default: the cores; at most {WORKERS_PER_CORE} per core)",
    )
    p.add_argument(
        "--executor",
        type=executor_kind,
        default="process",
        help="process (default), dask (a local Dask cluster) or a scheduler address",
    )
    p.add_argument("--no-encoder", action="store_true", help="leave out the encoder study")
    p.add_argument(
        "--encoder-controller",
        default=ENCODER_CONTROLLER,
        help=f"the encoder study's controller (default {ENCODER_CONTROLLER})",
    )
    g = p.add_argument_group("tuned", "every controller at its best (docs/tuning.md)")
    g.add_argument(
        "--gains",
        type=Path,
        default=None,
        metavar="FILE",
        help="a TOML file's [gains.NAME] tables (a tuned.toml) set in every cell of "
        "those controllers",
    )
    g.add_argument(
        "--tune",
        action="store_true",
        help="also tune every controller but the oracle on each arm at each --budgets "
        "(realistic sensing) and rank them at --budget, resumable in DIR/tuned",
    )
    g.add_argument(
        "--budget",
        type=positive_float("--budget"),
        default=3.0,
        help="the roughness ratio the tuned ranking is stated at (default 3)",
    )
    g.add_argument(
        "--budgets",
        type=budget_list,
        default=BUDGETS,
        help="comma-separated roughness ratios to tune at (default 1.5,3,6)",
    )
    g.add_argument(
        "--trials",
        type=positive_int("--trials"),
        default=30,
        help="trials of each tuning study (default 30)",
    )
    add_engine_options(p)
    p.set_defaults(func=cmd_arena)
    return p


def budget_list(text: str) -> tuple[float, ...]:
    """--budgets: comma-separated numbers > 0."""
    parse = positive_float("--budgets")
    values = tuple(parse(x) for x in text.split(","))
    if len(set(values)) != len(values):
        raise argparse.ArgumentTypeError(f"--budgets names a budget twice, got {text!r}")
    return tuple(sorted(values))


def gains_file(path: Path | None) -> dict:
    """The [gains.NAME] tables of a TOML file, as dotted names per controller."""
    if path is None:
        return {}
    data = load_toml(path)
    tables = data.get("gains")
    if not isinstance(tables, dict) or not tables:
        raise ConfigError("--gains", str(path), "has no [gains.NAME] tables")
    return {canonical_name(name): flatten(table) for name, table in tables.items()}


def _cells(args) -> list[dict]:
    """Every cell the command line asks for, stamped (each specification built: a cell
    that cannot run is refused here, before anything runs)."""
    check_controller_names("--controllers", args.controllers or ())
    try:
        cells = arena_cells(
            args.duration,
            args.arms,
            args.controllers,
            args.conditions,
            _engine(args),
            gains_file(args.gains),
        )
    except ConfigError as exc:  # named as the option that gave it
        if exc.field not in ("arms", "controllers", "conditions"):
            raise
        raise ConfigError(f"--{exc.field}", exc.value, exc.requirement) from None
    canonical_name(args.encoder_controller)  # a name given is checked, run or not
    if not args.no_encoder:
        cells += encoder_cells(args.duration, args.encoder_controller, engine=_engine(args))
    for arm in dict.fromkeys(c["arm"] for c in cells):  # memory and work, per arm
        spec = arm_spec(arm).with_duration(args.duration).replace(**engine_changes(args))
        loaded = spec.load_arm()
        spec.replace(controllers=spec.controllers[:1]).check_size(loaded)  # a cell: one run
        try:
            check_engine_plant(spec, loaded, {c["controller"] for c in cells if c["arm"] == arm})
        except ModelError as exc:  # an MJCF of another arm (MujocoModelError)
            if spec.mujoco_model is None:
                raise
            reason = f"cannot be the arena's {arm}: {exc}; choose the arms it models with --arms"
            raise ConfigError("--mjcf", spec.mujoco_model, reason) from None
    return [stamped(c) for c in cells]


def _tuned(args, cells, out: Path, names_of, executor) -> tuple[str, dict]:
    """--tune: every controller but the oracle tuned on each arm at each budget (into
    out/tuned, resumable), ranked at --budget: the ranking as Markdown, and the tunings
    ``{arm: {budget: record}}``."""
    from ..viz.tuning import ranking_markdown

    budgets = tuple(sorted(set(args.budgets) | {args.budget}))
    arms = list(dict.fromkeys(c["arm"] for c in cells))
    wanted = [c for c in dict.fromkeys(c["controller"] for c in cells) if c != "oracle"]
    tuned = tune_arena(
        arms,
        wanted,
        budgets,
        trials=args.trials,
        duration=args.duration,
        out=out,
        workers=args.workers,
        executor=executor,
        progress=not args.quiet,
        engine=engine_changes(args),
    )
    ranks = {arm: ranking(by_budget, args.budget) for arm, by_budget in tuned.items()}
    return ranking_markdown(ranks, args.budget, names_of), tuned


def _engine(args) -> dict:
    """The cells' engine keys (:func:`~dobac_pin.studies.arena.arena_cells`) from
    --engine and --mujoco-integrator: none for the default Pinocchio plant."""
    changes = engine_changes(args)
    if not changes:
        return {}
    keys = {"engine": changes.get("engine", "pinocchio")}
    if "mujoco_integrator" in changes:
        keys["integrator"] = changes["mujoco_integrator"]
    if "mujoco_model" in changes:
        keys["mjcf"] = changes["mujoco_model"]
    return keys


def titles(arms=()) -> dict[str, str]:
    """What the tables and figures call each arm (the arena's, and ``arms``) and
    condition."""
    named = {name: arm.title for name, arm in ARMS.items()}
    named.update({name: arena_arm(name).title for name in arms})
    return {**named, **CONDITIONS}


def cmd_arena(args) -> int:
    from ..viz import arena as figures  # (matplotlib: imported when drawing)
    from ..viz.tuning import plot_budget_front

    check_scenario_args(args)
    check_workers(args)
    out: Path = args.out
    check_paths(  # no output over the MJCF file, nor over another output
        [("--out", out / name, name) for name in (RECORDS, *OUTPUTS)],
        [("--mjcf", engine_changes(args).get("mujoco_model"), "the MJCF file")],
    )
    cells = _cells(args)
    records_file = out / RECORDS
    resume = records_file.is_file() and not args.force
    created = not out.exists()
    prepare_out_dir(out, force=resume or args.force)
    if args.force:
        records_file.unlink(missing_ok=True)
    workers = min(args.workers or cores(), len(cells))
    names_of = titles(dict.fromkeys(c["arm"] for c in cells))
    tuned_text, tuned = "", {}
    try:
        executor, closers = make_executor(args.executor, workers)
        try:
            records = sweep(
                arena_point,
                cells,
                executor=executor,
                out=records_file,
                max_workers=workers,
                progress=not args.quiet,
                identity=IDENTITY,
            )
            if args.tune:  # on the cells' engine and executor; resumable in out/tuned
                tuned_text, tuned = _tuned(args, cells, out, names_of, executor)
        finally:
            for closer in closers:
                closer.close()
    except BaseException:  # stopped before a cell was kept: leave no empty folder behind
        if created and out.is_dir() and not any(out.iterdir()):
            out.rmdir()
        raise
    table = assemble(records)
    series = encoder_series(records)
    first = arm_spec(cells[0]["arm"]).with_duration(args.duration).replace(**engine_changes(args))
    engine = engine_record(first.engine, first.mujoco_integrator, first.plant, first.mujoco_model)
    facts = [
        f"{len(records)} cells",
        engine_text(engine),
        f"duration {args.duration:g} s",
        f"metrics over the last {first.metric_window:g} s",
        f"at the gains of {args.gains} (the others at their defaults)"
        if args.gains is not None
        else "at default gains: each arm's gains from its specification, each controller's "
        "defaults on it",
    ]
    with output_folder(out, force=True):
        write_atomic(
            out / "arena.md",
            lambda f: f.write(
                figures.markdown(table, names_of, " · ".join(facts), series)
                + (f"\n{tuned_text}" if tuned_text else "")
            ),
            mode="w",
        )
        write_atomic(
            out / "arena.csv", lambda f: f.write(figures.csv_text(table, engine)), mode="w"
        )
        drawn = [figures.plot_heatmap(table, out / "arena_heatmap.png", names_of)]
        if series:
            drawn.append(figures.plot_encoder(series, out / "encoder.png"))
        if tuned_text:
            write_atomic(out / "tuned.md", lambda f: f.write(tuned_text), mode="w")
            drawn += [
                plot_budget_front(by, out / f"pareto_{arm_folder(arm)}.png", names_of.get(arm, arm))
                for arm, by in tuned.items()
            ]
        report = figures.write_arena_report(out, table, names_of, facts, series, drawn)
    print("At default gains:" if args.gains is None else f"At the gains of {args.gains}:")
    print(figures.markdown(table, names_of, fields=("Mz", "Mz_ratio_pd"), worst=False))
    if tuned_text:
        print(tuned_text)
    failed = [r for r in records if "error" in r and "divergence" not in r]
    diverged = sum("divergence" in r for r in records)
    print(
        f"wrote {records_file}, {out}/arena.md, arena.csv, {len(drawn)} figures, {report}: "
        f"{len(records)} cells, {diverged} diverged, {len(failed)} failed"
    )
    for rec in failed[:5]:
        print(
            f"  failed: {rec['params']['controller']} on {rec['params']['arm']}, "
            f"{rec['params']['condition']}: {rec['error']}"
        )
    if not args.no_show:
        show(drawn)
    return 1 if failed else 0
