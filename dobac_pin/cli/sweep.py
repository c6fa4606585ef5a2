"""``dobac-pin sweep``: a grid of payloads and disturbance scales on any arm.

    dobac-pin sweep --robot NAME_OR_PATH --grid payload=0,0.5,1 --grid disturbance=0.5,1,2
                    [--controllers dobac,ac] [--executor process|dask|ADDRESS] [--workers N]
                    [--payload-frame FRAME] --out DIR  [every option of simulate]

Each grid point is one closed-loop run (every controller at every combination); the
records stream to DIR/results.jsonl (resumable: the same command again skips what is
done) and a summary table is printed. ``payload`` [kg] goes to the arm's tool frame
unless --payload-frame names another; ``disturbance`` scales the plant's disturbance.
"""

from __future__ import annotations

import argparse
import hashlib
import itertools
import json
import os
from functools import partial
from pathlib import Path

from ..control.registry import canonical_name
from ..exceptions import ConfigError
from ..io import prepare_out_dir, write_json
from ..studies.sweep import GRID_NAMES, run_point, run_points, sweep
from .options import add_run_options, prepare_run


def _grid(text: str) -> tuple[str, list[float]]:
    name, sep, values = text.partition("=")
    if not sep or name not in GRID_NAMES:
        raise argparse.ArgumentTypeError(
            f"--grid takes NAME=v1,v2,... with NAME one of {', '.join(GRID_NAMES)}, got {text!r}"
        )
    try:
        numbers = [float(v) for v in values.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--grid {name}: values must be numbers") from None
    if not numbers or any(not (x >= 0 and x < float("inf")) for x in numbers):
        raise argparse.ArgumentTypeError(f"--grid {name}: values must be finite and >= 0")
    return name, numbers


def add_sweep_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "sweep", help="a grid of payloads and disturbance scales, streamed and resumable",
        description="A grid of payloads and disturbance scales on any arm: one run per "
                    "controller and grid point, streamed to DIR/results.jsonl, resumable.",
    )  # fmt: skip
    add_run_options(p)
    p.add_argument(
        "--grid",
        type=_grid,
        action="append",
        default=[],
        help="NAME=v1,v2,... with NAME payload [kg] or disturbance [scale] (repeatable)",
    )
    p.add_argument("--payload-frame", help="frame for the grid's payload (default: tool frame)")
    p.add_argument(
        "--executor",
        default="process",
        help="process (default), dask (a local Dask cluster) or a scheduler address",
    )
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: cores)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--force", action="store_true", help="start over in a folder of another sweep")
    p.add_argument(
        "--no-batch",
        action="store_true",
        help="run every point alone (default: batched rollouts where they apply)",
    )
    p.set_defaults(func=cmd_sweep)
    return p


def _executor(kind: str, workers: int | None):
    if kind == "process":
        return None, None
    try:
        import distributed
    except ImportError:
        raise ConfigError("--executor", kind, "needs Dask: pip install 'dobac-pin[dask]'") from None
    if kind == "dask":
        cluster = distributed.LocalCluster(n_workers=workers or None, threads_per_worker=1,
                                           dashboard_address=None)  # fmt: skip
        client = distributed.Client(cluster)
    else:
        try:
            client = distributed.Client(kind, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise ConfigError("--executor", kind, f"no Dask scheduler there ({exc})") from None
    return client.get_executor(), client


def _file_hashes(*paths) -> dict[str, str]:
    """sha256 of each argument that names a file."""
    out = {}
    for p in paths:
        if p is not None and Path(str(p)).is_file():
            out[str(p)] = hashlib.sha256(Path(str(p)).read_bytes()).hexdigest()
    return out


def cmd_sweep(args) -> int:
    if args.workers is not None and args.workers < 1:
        raise ConfigError("--workers", args.workers, "must be >= 1")
    arm, spec, _ = prepare_run(args)  # validates every option once, here
    if args.payload_frame is not None:
        arm.frame_id(args.payload_frame)
    options = {k: v for k, v in vars(args).items() if k not in ("func", "command", "grid")}
    options["out"] = str(args.out)
    grid = dict(args.grid)
    names = [canonical_name(c) for c in spec.controllers]
    axes = [(n, grid[n]) for n in GRID_NAMES if n in grid]
    points = [
        {"controller": c, **dict(zip([a for a, _ in axes], combo, strict=True))}
        for c in names
        for combo in itertools.product(*[values for _, values in axes])
    ]
    # What makes this sweep this sweep: a rerun with the same identity resumes it. The
    # run specification as resolved, and the contents of every file it was read from (a
    # TOML file, a CSV reference, a URDF), so that an edited file is another sweep.
    identity = {"robot": args.robot, "options": {k: v for k, v in options.items()
                                                 if k not in ("quiet", "force", "executor",
                                                              "workers", "no_batch")},
                "grid": grid, "spec": repr(spec),
                "files": _file_hashes(args.config, args.reference, args.robot)}  # fmt: skip
    spec_file = args.out / "sweep.json"
    if args.out.is_dir() and spec_file.is_file() and not args.force:
        previous = json.loads(spec_file.read_text())
        if previous != json.loads(json.dumps(identity, default=str)):
            raise ConfigError("--out", str(args.out),
                              "holds another sweep (other options or grid); pass --force")  # fmt: skip
    elif args.out.exists() and not spec_file.is_file():
        prepare_out_dir(args.out, args.force)
    args.out.mkdir(parents=True, exist_ok=True)
    if args.force and (args.out / "results.jsonl").exists():
        (args.out / "results.jsonl").unlink()
    write_json(spec_file, json.loads(json.dumps(identity, default=str)))
    executor, client = _executor(args.executor, args.workers)
    try:
        chunk = max(1, -(-len(points) // (args.workers or os.cpu_count() or 1)))
        # Batched rollouts pay off from about 8 runs per worker (their compiled kernels
        # take a few seconds to load in each worker process).
        batch = arm.vector_space and not args.no_batch and chunk >= 8
        records = sweep(partial(run_point, spec, args.payload_frame), points, executor=executor,
                        out=args.out / "results.jsonl", max_workers=args.workers,
                        progress=not args.quiet, chunk_size=chunk,
                        batch_fn=partial(run_points, spec, args.payload_frame) if batch else None)  # fmt: skip
    finally:
        if client is not None:
            client.close()
    head = f"{'controller':<14}" + "".join(f"{a:>13}" for a, _ in axes) + f"{'max Mz [rad]':>15}"
    print(head)
    print("-" * len(head))
    for rec in records:
        p = rec["params"]
        cells = "".join(f"{p[a]:>13g}" for a, _ in axes)
        tail = (f"{max(rec['result']['Mz']):>15.4g}" if "result" in rec
                else "   error: " + rec["error"])  # fmt: skip
        print(f"{p['controller']:<14}{cells}{tail}")
    failed = sum("error" in r for r in records)
    print(f"wrote {args.out}/results.jsonl: {len(records)} runs, {failed} failed")
    return 1 if failed else 0
