"""``dobac-pin sweep``: a grid of payloads, disturbance scales and gains on any arm.

    dobac-pin sweep --robot NAME_OR_PATH --grid payload=0,0.5,1 --grid disturbance=0.5,1,2
                    [--grid adrc.bandwidth=80,160,320]
                    [--controllers dobac,ac] [--executor process|dask|ADDRESS] [--workers N]
                    [--payload-frame FRAME] --out DIR  [every option of simulate]

Each grid point is one closed-loop run (every controller at every combination); the
records stream to DIR/results.jsonl (resumable: the same command again skips what is
done) and a summary table is printed. ``payload`` [kg] goes to the arm's tool frame
unless --payload-frame names another; ``disturbance`` scales the plant's disturbance;
``CONTROLLER.GAIN`` sets that controller's gain (its other controllers' runs do not
repeat over it: a gain axis varies its own controller only).
"""

from __future__ import annotations

import argparse
import hashlib
import itertools
import json
import math
import sys
import warnings
from functools import partial
from pathlib import Path

from .._validation import check_paths
from ..control.gains import gain_specs, parse_gain
from ..control.registry import REGISTRY, canonical_name, split_gain_name
from ..exceptions import ConfigError, SweepFileError, shown
from ..io import prepare_out_dir, write_json
from ..sim.metrics import joint_units
from ..studies.sweep import (
    GRID_NAMES,
    MAX_SETS,
    WORKERS_PER_CORE,
    cores,
    point_spec,
    run_point,
    run_points,
    sweep,
)
from .arg_types import positive_int
from .common import PROG, check_workers, executor_kind, make_executor
from .options import add_run_options, prepare_run
from .paths import run_inputs


def _grid(text: str) -> tuple[str, list]:
    """An argparse type: NAME=v1,v2,... with distinct finite values >= 0 (payload,
    disturbance), or CONTROLLER.GAIN=v1,v2,... with distinct values as written (read in
    the gain's type once the specification is known, :func:`gain_axes`)."""
    name, sep, values = text.partition("=")
    name = name.strip()
    if not sep or (name not in GRID_NAMES and "." not in name):
        raise argparse.ArgumentTypeError(
            f"--grid takes NAME=v1,v2,... with NAME one of {', '.join(GRID_NAMES)} or "
            f"CONTROLLER.GAIN (e.g. adrc.bandwidth=80,160,320), got {shown(text)}"
        )
    items = [v.strip() for v in values.split(",")]
    if items == [""]:
        raise argparse.ArgumentTypeError(f"--grid {name}= has no values: give {name}=v1,v2,...")
    if "" in items:
        raise argparse.ArgumentTypeError(
            f"--grid {name}: an empty value in {shown(values)} (a comma too many?)"
        )
    if name not in GRID_NAMES:
        if len(set(items)) != len(items):
            twice = next(x for x in items if items.count(x) > 1)
            raise argparse.ArgumentTypeError(f"--grid {name}: {twice} is given twice")
        return name, items
    numbers = []
    for item in items:
        try:
            x = float(item)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"--grid {name}: values must be numbers, got {shown(item)}"
            ) from None
        if not (x >= 0 and x < float("inf")):
            raise argparse.ArgumentTypeError(
                f"--grid {name}: values must be finite and >= 0, got {shown(item)}"
            )
        if x in numbers:
            raise argparse.ArgumentTypeError(f"--grid {name}: {item} is given twice")
        numbers.append(x)
    return name, numbers


def add_sweep_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "sweep",
        help="a grid of payloads and disturbance scales, streamed and resumable",
        description="A grid of payloads and disturbance scales on any arm: one run per "
        "controller and grid point, streamed to DIR/results.jsonl, resumable.",
    )
    add_run_options(p)
    p.add_argument(
        "--grid",
        type=_grid,
        action="append",
        default=[],
        help="NAME=v1,v2,... with NAME payload [kg], disturbance [scale] or a gain "
        "CONTROLLER.GAIN (e.g. adrc.bandwidth=80,160,320; repeatable)",
    )
    p.add_argument("--payload-frame", help="frame for the grid's payload (default: tool frame)")
    p.add_argument(
        "--executor",
        type=executor_kind,
        default="process",
        help="process (default), dask (a local Dask cluster) or a scheduler address",
    )
    p.add_argument(
        "--workers",
        type=positive_int("--workers"),
        default=None,
        help=f"worker processes (default: the cores; at most {WORKERS_PER_CORE} per "
        "core, and never more than there are runs)",
    )
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--force", action="store_true", help="start over in a folder of another sweep")
    p.add_argument(
        "--no-batch",
        action="store_true",
        help="run every point alone (default: batched rollouts where they apply)",
    )
    p.set_defaults(func=cmd_sweep)
    return p


def _file_hashes(*paths) -> dict[str, str]:
    """sha256 of each argument that names a file."""
    out = {}
    for p in paths:
        if p is not None and Path(str(p)).is_file():
            out[str(p)] = hashlib.sha256(Path(str(p)).read_bytes()).hexdigest()
    return out


def _axes(args, controllers: int) -> list[tuple[str, list[float]]]:
    """The grid's axes, each given once, of at most MAX_SETS runs in all (checked before
    any point is made)."""
    if not args.grid:
        raise ConfigError(
            "--grid",
            None,
            "a sweep needs at least one --grid NAME=v1,v2,... "
            "(one run of each controller: dobac-pin simulate)",
        )
    seen = [name for name, _ in args.grid]
    for name in seen:
        if seen.count(name) > 1:
            raise ConfigError(
                "--grid", name, f"is given twice: put all its values in one --grid {name}=v1,v2,..."
            )
    grid = dict(args.grid)
    axes = [(n, grid[n]) for n in GRID_NAMES if n in grid]
    axes += [(n, v) for n, v in args.grid if n not in GRID_NAMES]
    runs = math.prod([controllers, *(len(v) for _, v in axes)])
    if runs > MAX_SETS:
        sizes = " x ".join([f"{controllers} controllers", *(f"{len(v)} {n}" for n, v in axes)])
        raise ConfigError(
            "--grid",
            f"{sizes} = {runs:,} runs",
            f"a sweep takes at most {MAX_SETS:,}: split it into several",
        )
    return axes


def gain_axes(axes, spec, arm, names) -> list[tuple[str, list]]:
    """The grid's axes with each gain axis named canonically (``dobac.ka3`` ->
    ``controller1.ka3``) and its values read in the gain's type; a gain of a controller
    the sweep does not run is refused (ConfigError), an unknown one names the valid ones."""
    out = []
    for axis, values in axes:
        if axis in GRID_NAMES:
            out.append((axis, values))
            continue
        name, gain = split_gain_name(axis)
        if name not in names:
            raise ConfigError(
                "--grid",
                axis,
                f"sets a gain of {name}, which the sweep does not run "
                f"(--controllers {','.join(names)})",
            )
        gains = spec.gains_for(name, arm)
        out.append((f"{name}.{gain}", [parse_gain(gains, gain, v, name) for v in values]))
    canonical = [a for a, _ in out]
    for axis in canonical:
        if canonical.count(axis) > 1:
            raise ConfigError("--grid", axis, "is given twice (under two names)")
    return out


def _structural(axis: str) -> bool:
    """A gain axis that changes a controller's array sizes (an RBF layer's nodes, the
    critic's shape): its points cannot share a batched rollout."""
    name, _, gain = axis.partition(".")
    specs = {s.name: s for s in gain_specs(REGISTRY[name].gains)}
    return specs[gain].integer or specs[gain].choices is not None


def _points(names, axes) -> list[dict]:
    """Every controller at every combination of the axes that concern it (a gain axis
    concerns its own controller only)."""
    points = []
    for c in names:
        mine = [(a, v) for a, v in axes if a in GRID_NAMES or a.partition(".")[0] == c]
        for combo in itertools.product(*[values for _, values in mine]):
            points.append({"controller": c, **dict(zip([a for a, _ in mine], combo, strict=True))})
    return points


IDENTITY_KEYS = ("robot", "options", "grid", "spec", "files")


def _previous(spec_file: Path):
    """The identity stored in a sweep folder's sweep.json."""
    try:
        previous = json.loads(spec_file.read_bytes().decode())
    except (ValueError, UnicodeDecodeError) as exc:
        raise SweepFileError(spec_file, f"not JSON ({exc})") from None
    if not (isinstance(previous, dict) and set(previous) == set(IDENTITY_KEYS)):
        got = sorted(previous) if isinstance(previous, dict) else type(previous).__name__
        raise SweepFileError(spec_file, f"a sweep.json holds {list(IDENTITY_KEYS)}, got {got}")
    return previous


def max_by_unit(record: dict, units: list[str]) -> dict[str, float]:
    """The largest Mz of a run's metrics record over the joints of each unit (rad, m):
    the record's own units (``record["units"]["Mz"]``), else ``units`` (the arm's)."""
    own = list((record.get("units") or {}).get("Mz") or [])
    mz = record["Mz"]
    worst: dict[str, float] = {}
    for value, unit in zip(mz, own if len(own) == len(mz) else units, strict=True):
        worst[unit] = max(worst.get(unit, -math.inf), value)
    return worst


def print_table(records: list[dict], axes, units: list[str]) -> None:
    """One row per run: its controller, grid point and largest Mz, one column per unit
    of the arm's joints (a revolute and a prismatic joint's Mz do not compare)."""
    columns = list(dict.fromkeys(units))
    head = (
        f"{'controller':<14}"
        + "".join(f"{a:>13}" for a, _ in axes)
        + "".join(f"{f'max Mz [{u}]':>15}" for u in columns)
    )
    print(head)
    print("-" * len(head))
    for rec in records:
        p = rec["params"]
        cells = "".join(
            f"{p[a]:>13g}" if isinstance(p.get(a), int | float) else f"{p.get(a, '-'):>13}"
            for a, _ in axes
        )
        if "result" in rec:
            worst = max_by_unit(rec["result"], units)
            tail = "".join(f"{worst.get(u, math.nan):>15.4g}" for u in columns)
        else:
            tail = "   error: " + rec["error"]
        print(f"{p['controller']:<14}{cells}{tail}")


def cmd_sweep(args) -> int:
    check_workers(args)
    arm, spec, _ = prepare_run(args)  # validates every option once, here
    if args.payload_frame is not None:
        arm.frame_id(args.payload_frame)
    names = [canonical_name(c) for c in spec.controllers]
    axes = gain_axes(_axes(args, len(names)), spec, arm, names)
    # (Not the folder itself: a sweep folder moved elsewhere resumes there.)
    options = {k: v for k, v in vars(args).items() if k not in ("func", "command", "grid", "out")}
    points = _points(names, axes)
    for axis, values in axes:  # each value makes a valid plant (a bounded mass, ...)
        owner = axis.partition(".")[0] if axis not in GRID_NAMES else names[0]
        for value in values:
            valued = point_spec(spec, arm, {"controller": owner, axis: value}, args.payload_frame)
            valued.check_size(arm)  # (a gain's value too: an RBF layer's nodes)
            if spec.engine != "pinocchio" and value == values[-1]:
                with warnings.catch_warnings():  # a check: the runs say what it warns of
                    warnings.simplefilter("ignore")
                    valued.build_plant(arm)  # (its payload frame in an MJCF model, ...)
    # What makes this sweep this sweep: a rerun with the same identity resumes it. The
    # run specification as resolved, and the contents of every file it was read from (a
    # TOML file, a CSV reference, a URDF), so that an edited file is another sweep.
    identity = {
        "robot": args.robot,
        "options": {
            k: v
            for k, v in options.items()
            if k not in ("quiet", "force", "executor", "workers", "no_batch")
        },
        "grid": dict(axes),
        "spec": repr(spec),
        "files": _file_hashes(args.config, args.reference, args.robot),
    }
    identity = json.loads(json.dumps(identity, default=str))
    tag = hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()[:16]
    spec_file, results = args.out / "sweep.json", args.out / "results.jsonl"
    if args.out.exists() and not args.out.is_dir():
        raise ConfigError("--out", str(args.out), "is a file, not a folder")
    check_paths(
        [("--out", spec_file, "sweep.json"), ("--out", results, "results.jsonl")],
        run_inputs(args, arm, spec),
    )
    resume = spec_file.is_file() and not args.force
    if resume and _previous(spec_file) != identity:
        raise ConfigError(
            "--out", str(args.out), "holds another sweep (other options or grid); pass --force"
        )
    workers = min(args.workers or cores(), len(points))
    if args.workers is not None and args.workers > workers and not args.quiet:
        print(
            f"{PROG}: note: {len(points)} runs: {workers} worker processes, not {args.workers}",
            file=sys.stderr,
        )
    executor, closers = make_executor(args.executor, workers)
    try:
        # A writable folder (checked before anything runs), of no other results unless
        # --force, which starts over.
        prepare_out_dir(args.out, force=resume or args.force)
        if args.force:
            results.unlink(missing_ok=True)
        write_json(spec_file, identity)
        chunk = -(-len(points) // workers)
        # Batched rollouts pay off from about 8 runs per worker (their compiled kernels
        # take a few seconds to load in each worker process); they run no sensor model,
        # no model error and the Pinocchio plant only.
        batchable = spec.sensor is None and spec.model_error is None and spec.engine == "pinocchio"
        batchable = batchable and not any(_structural(a) for a, _ in axes if a not in GRID_NAMES)
        batch = arm.vector_space and not args.no_batch and chunk >= 8 and batchable
        batch_fn = partial(run_points, spec, args.payload_frame) if batch else None
        # A damaged results.jsonl is refused (SweepFileError) before anything runs.
        records = sweep(
            partial(run_point, spec, args.payload_frame),
            points,
            executor=executor,
            out=results,
            max_workers=workers,
            progress=not args.quiet,
            chunk_size=chunk,
            identity=tag,
            batch_fn=batch_fn,
        )
    finally:
        for closer in closers:
            closer.close()
    print_table(records, axes, joint_units(arm))
    failed = sum("error" in r for r in records)
    print(f"wrote {args.out}/results.jsonl: {len(records)} runs, {failed} failed")
    return 1 if failed else 0
