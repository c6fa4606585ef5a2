"""Parameter sweeps on any ``concurrent.futures.Executor``, streamed to JSON lines, resumable.

    records = sweep(fn, [{"payload": 0.0}, {"payload": 0.5}], out="results.jsonl")

``fn(params)`` is called once per parameter set (in worker processes by default; a Dask
``Client(...).get_executor()`` or mpi4py's ``MPIPoolExecutor()`` work the same way, and
the core imports neither). The answer is one record per set, in input order:
``{"params": ..., "result": ...}`` or ``{"params": ..., "error": "Type: message"}`` for a
run that raised (the sweep goes on). With ``out``, every finished record is written to a
JSON-lines file, atomically (a temporary file, then a rename), so the file is always
whole; running the same sweep into the same file again skips the sets already there,
after Ctrl-C or a crash, with nothing run twice or duplicated.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import os
import re
import traceback
import warnings
from collections.abc import Callable, Iterable, Mapping
from concurrent.futures import Executor, as_completed
from contextlib import contextmanager, nullcontext
from dataclasses import replace
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..exceptions import ConfigError, DivergenceError, SweepFileError, shown
from ..io import prepare_out_dir, write_atomic
from ..model.arm import Arm
from ..plant.config import Payload
from ..progress import ProgressBar
from ..sim.metrics import run_record
from ._pool import WORKERS_PER_CORE, cores, max_workers_limit, own_pool, stop_workers
from .presets import STUDIES
from .runner import run, run_batch
from .spec import ArmSource, RunSpec


def _jsonable(obj):
    """Plain JSON types from numpy arrays and scalars, tuples and dataclass-free mappings."""
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def params_key(params: Mapping) -> str:
    """A stable identity of a parameter set (its canonical JSON, hashed)."""
    text = json.dumps(_jsonable(params), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _outcome(value) -> dict:
    """A set's record from what its function returned: a run that diverged (a metrics
    record with an ``error``, see dobac_pin.sim.run_record) is recorded as an error, with
    its facts, as an exception is."""
    value = _jsonable(value)
    if isinstance(value, Mapping) and "error" in value:
        return {
            "error": value["error"],
            **({"divergence": value["divergence"]} if "divergence" in value else {}),
        }
    return {"result": value}


def _call(fn: Callable, params: Mapping) -> dict:
    """Run one set in the worker; an exception becomes an error record."""
    try:
        return _outcome(fn(params))
    except Exception as exc:  # noqa: BLE001 - a failing run is recorded, the sweep goes on
        last = traceback.extract_tb(exc.__traceback__)[-1:] or [None]
        where = f" ({last[0].filename}:{last[0].lineno})" if last[0] else ""
        record = {"error": f"{type(exc).__name__}: {exc}{where}"}
        if isinstance(exc, DivergenceError):
            record["divergence"] = exc.record()
        return record


def _call_chunk(fn: Callable, batch_fn: Callable | None, chunk: list[Mapping]) -> list[dict]:
    """Run a chunk of sets in one worker: through ``batch_fn`` (one batched rollout) when
    given, falling back to ``fn`` set by set if the batch as a whole fails."""
    if batch_fn is not None:
        try:
            results = batch_fn(chunk)
            if len(results) == len(chunk):
                return [_outcome(r) for r in results]
        except Exception:  # noqa: BLE001 - isolate the failing set(s) below
            pass
    return [_call(fn, p) for p in chunk]


MAX_SETS = 100_000  # the most parameter sets of one sweep (its file is rewritten per record)
RECORD_KEYS = frozenset({"key", "sweep", "params", "result", "error", "divergence"})


def _record_problem(rec, identity: str | None) -> str | None:
    """What is wrong with one line of a sweep file read as JSON, or None."""
    if not isinstance(rec, dict):
        return f"a JSON {type(rec).__name__}, not a record (an object)"
    if not isinstance(rec.get("key"), str) or not isinstance(rec.get("params"), dict):
        return "a record needs a string 'key' and an object 'params'"
    if extra := set(rec) - RECORD_KEYS:
        return f"unknown fields {sorted(extra)} (a record has {sorted(RECORD_KEYS)})"
    if ("result" in rec) == ("error" in rec):
        return "a record has exactly one of 'result' and 'error'"
    if rec["key"] != params_key(rec["params"]):
        return f"key {shown(rec['key'])} is not that of its params (edited by hand?)"
    if identity is not None and rec.get("sweep") != identity:
        theirs = rec.get("sweep", "none given")
        return (
            f"a record of another sweep ({theirs}, this one is {identity}): copied from "
            "elsewhere, or written by an older dobac-pin"
        )
    return None


def read_records(path: str | Path, identity: str | None = None) -> dict[str, dict]:
    """The records already in a sweep file, by parameter key.

    Raises SweepFileError for a file that is not one (not UTF-8 text, a line that is not
    JSON or not a record, a record whose key does not match its params, a set twice, a
    record of another sweep than ``identity`` when it is given: see :func:`sweep`). A
    last line cut short (no newline, not JSON: a crash artefact) is dropped with a warning,
    and its set runs again."""
    path = Path(path)
    done: dict[str, dict] = {}
    if not path.exists():
        return done
    if not path.is_file():
        raise ConfigError("out", str(path), "is not a file")
    try:
        text = path.read_bytes().decode()
    except UnicodeDecodeError as exc:
        raise SweepFileError(path, f"not UTF-8 text (byte {exc.start})") from None
    lines = text.split("\n")
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except ValueError as exc:
            if number == len(lines):  # no newline after it: cut short by a crash
                warnings.warn(
                    f"{path}: dropped its last line, cut short (a sweep killed while "
                    "writing it?); that set runs again",
                    stacklevel=2,
                )
                break
            raise SweepFileError(path, f"line {number} is not JSON ({exc})") from None
        if problem := _record_problem(rec, identity):
            raise SweepFileError(path, f"line {number}: {problem}")
        if rec["key"] in done:
            raise SweepFileError(path, f"line {number} repeats the set {rec['params']}")
        done[rec["key"]] = rec
    return done


def _write(path: Path, records: Iterable[dict]) -> None:
    text = "".join(json.dumps(r, sort_keys=True) + "\n" for r in records)
    write_atomic(path, lambda f: f.write(text), mode="w")


def _is_our_temporary(path: Path, name: str) -> bool:
    """A temporary file of write_atomic for the file ``name`` (its mkstemp pattern)."""
    return re.fullmatch(rf"\.{re.escape(name)}\.[A-Za-z0-9_]{{8}}\.tmp", path.name) is not None


@contextmanager
def _holding(path: Path):
    """Hold the sweep file ``path`` for this sweep: an exclusive lock on a hidden file
    beside it (released by the system however the process ends), so that a second sweep
    into the same file at the same time is refused. Under the lock, temporary files of
    ``path`` can only be left by a sweep that was killed while writing: they are removed."""
    prepare_out_dir(path.parent, force=True, name="out")  # a writable folder, or refused
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows: no lock, no clean-up
        yield
        return
    lock = path.with_name(f".{path.name}.lock")
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise ConfigError(
                "out",
                str(path),
                "is being written by another sweep running now: wait for it, or write elsewhere",
            ) from None
        try:
            if os.stat(lock).st_ino == os.fstat(fd).st_ino:
                break  # (else the lock file was removed by the sweep before: take the new one)
        except FileNotFoundError:
            pass
        os.close(fd)
    try:
        for stale in path.parent.iterdir():
            if _is_our_temporary(stale, path.name):
                stale.unlink(missing_ok=True)
        yield
    finally:
        lock.unlink(missing_ok=True)
        os.close(fd)


def _check_workers(max_workers) -> None:
    limit = max_workers_limit()
    if max_workers is not None and not (isinstance(max_workers, int) and 1 <= max_workers <= limit):
        raise ConfigError(
            "max_workers",
            max_workers,
            f"must be an integer from 1 to {limit} "
            f"({WORKERS_PER_CORE} per core of this machine's {cores()})",
        )


def sweep(
    fn: Callable[[Mapping], object],
    params: Iterable[Mapping],
    executor: Executor | None = None,
    out: str | Path | None = None,
    max_workers: int | None = None,
    progress: bool = True,
    retry_errors: bool = False,
    batch_fn: Callable[[list[Mapping]], list] | None = None,
    chunk_size: int = 1,
    identity: str | None = None,
) -> list[dict]:
    """Run ``fn`` on every parameter set; one record per set, in input order.

    ``executor``: any concurrent.futures.Executor (default: a process pool of at most
    ``max_workers`` (default: the cores; never more than there are chunks to run, nor
    than WORKERS_PER_CORE per core), shut down at the end, whose workers end with this
    process however it ends). ``out``: the JSON-lines file to stream to and resume from;
    records there (errors too, unless ``retry_errors``) are not run again; a second sweep
    into the same file at the same time is refused. ``batch_fn`` (with ``chunk_size`` >
    1): a function running a list of sets at once (a batched rollout,
    :mod:`dobac_pin.sim.batch`), given chunks of that size; a chunk whose batch fails
    runs set by set through ``fn``, so one bad set stays one error record. At most
    MAX_SETS sets. ``identity``: what names this sweep (e.g. a hash of what defines it
    beyond the parameter sets): stored in every record, and records in ``out`` of another
    identity are refused (SweepFileError) rather than taken for this sweep's.
    """
    if not (isinstance(chunk_size, int) and chunk_size >= 1):
        raise ConfigError("chunk_size", chunk_size, "must be a positive integer")
    _check_workers(max_workers)
    sets = [dict(p) for p in itertools.islice(params, MAX_SETS + 1)]
    if len(sets) > MAX_SETS:
        raise ConfigError(
            "params",
            f"more than {MAX_SETS:,} sets",
            f"a sweep takes at most {MAX_SETS:,}: split it into several",
        )
    keys = [params_key(p) for p in sets]
    path = Path(out) if out is not None else None
    if path is not None and path.exists() and not path.is_file():
        raise ConfigError("out", str(path), "is not a file")
    with _holding(path) if path is not None else nullcontext():
        done = read_records(path, identity) if path is not None else {}
        if retry_errors:
            done = {k: r for k, r in done.items() if "error" not in r}
        todo = {}
        for key, p in zip(keys, sets, strict=True):
            if key not in done and key not in todo:
                todo[key] = p
        bar = ProgressBar("sweep", enabled=progress)
        total = len(set(keys))
        finished = len(set(keys) & set(done))
        items = list(todo.items())
        size = chunk_size if batch_fn is not None else 1
        chunks = [items[i : i + size] for i in range(0, len(items), size)]
        tag = {} if identity is None else {"sweep": identity}

        def record(chunk: list, outcomes: list[dict]) -> None:
            nonlocal finished
            for (key, p), outcome in zip(chunk, outcomes, strict=True):
                done[key] = {"key": key, **tag, "params": _jsonable(p), **outcome}
            finished += len(chunk)
            if path is not None:
                _write(path, done.values())
            bar(finished, total)

        if chunks:
            _run(fn, batch_fn, chunks, executor, max_workers, record)
        else:
            bar(total, total)
    return [{k: v for k, v in done[key].items() if k not in ("key", "sweep")} for key in keys]


def _run(fn, batch_fn, chunks: list, executor, max_workers: int | None, record) -> None:
    """Run the chunks on the executor (or a pool of our own), ``record(chunk, outcomes)``
    as each ends."""
    own = executor is None
    pool = executor or own_pool(min(max_workers or cores(), len(chunks)))
    futures = {}
    try:
        for chunk in chunks:
            futures[pool.submit(_call_chunk, fn, batch_fn, [p for _, p in chunk])] = chunk
        for future in as_completed(futures):
            chunk = futures[future]
            try:
                outcomes = future.result()
            except Exception as exc:  # noqa: BLE001 - the worker itself died
                outcomes = [{"error": f"{type(exc).__name__}: {exc}"}] * len(chunk)
            record(chunk, outcomes)
    except BaseException:  # Ctrl-C, SIGTERM (SystemExit), an error: stop, do not wait
        for future in futures:
            future.cancel()
        if own:
            stop_workers(pool)
        raise
    finally:
        if own:
            pool.shutdown(wait=True, cancel_futures=True)


# --------------------------------------------------------------------------- grid points

GRID_NAMES = ("payload", "disturbance")


def point_spec(
    spec: RunSpec, arm: Arm, point: Mapping, payload_frame: str | None = None
) -> RunSpec:
    """The specification of a grid point: ``payload`` [kg] at ``payload_frame`` (default:
    the arm's tool frame), ``disturbance`` a scale on the plant's disturbance torque,
    ``controller`` the one controller to run, and any gain by its dotted name
    (``"adrc.bandwidth": 320.0``, :meth:`RunSpec.with_gains`)."""
    plant = spec.plant
    gains = {k: v for k, v in point.items() if "." in k}
    unknown = set(point) - {"controller", *GRID_NAMES, *gains}
    if unknown or "controller" not in point:
        raise ConfigError(
            "point",
            dict(point),
            f"takes controller, {', '.join(GRID_NAMES)} and gains (CONTROLLER.GAIN)",
        )
    if gains:
        spec = spec.with_gains(gains)
    mass = float(point.get("payload", 0.0))
    if not mass >= 0:
        raise ConfigError("payload", mass, "must be >= 0 [kg]")
    if mass > 0:
        frame = payload_frame or arm.tool_frame
        plant = replace(plant, payloads=(*plant.payloads, Payload(mass, frame)))
    scale = float(point.get("disturbance", 1.0))
    if not scale >= 0:
        raise ConfigError("disturbance", scale, "must be a scale >= 0")
    if scale != 1.0:
        if plant.disturbance is None:
            raise ConfigError(
                "disturbance", scale, "scales the plant's disturbance, and it has none"
            )
        plant = replace(plant, disturbance=plant.disturbance.scaled(scale))
    return spec.replace(plant=plant, controllers=(point["controller"],))


@lru_cache(maxsize=8)
def _cached_arm(source: ArmSource) -> Arm:
    return source.load()


def _arm(source: ArmSource | None) -> Arm:
    """The arm of a sweep, loaded once per worker process."""
    if source is None:
        raise ConfigError(
            "spec.arm",
            None,
            "a sweep's run specification must name its arm "
            "(RunSpec(arm=ArmSource(...)), as defaults_for(arm, source) does)",
        )
    return _cached_arm(source)


def run_point(spec: RunSpec, payload_frame: str | None, point: Mapping) -> dict:
    """One grid point (a worker's job): the point's run of ``spec``, its metrics record."""
    arm = _arm(spec.arm)
    # workers=1: the sweep's pool has the cores already
    outcome = run(point_spec(spec, arm, point, payload_frame), arm=arm, workers=1)
    return outcome.records[point["controller"]]


def run_points(spec: RunSpec, payload_frame: str | None, points: list[Mapping]) -> list[dict]:
    """Several grid points as batched rollouts, one per controller (the same records as
    :func:`run_point` gives, in the order of ``points``). A specification with a sensor
    model or a model error, which batches do not run, goes point by point."""
    if spec.sensor is not None or spec.model_error is not None:
        return [run_point(spec, payload_frame, p) for p in points]
    arm = _arm(spec.arm)
    records: list[dict | None] = [None] * len(points)
    by_controller: dict[str, list[int]] = {}
    for i, p in enumerate(points):
        by_controller.setdefault(p["controller"], []).append(i)
    for name, idx in by_controller.items():
        specs = [point_spec(spec, arm, points[i], payload_frame) for i in idx]
        for i, result in zip(idx, run_batch(specs, name, arm), strict=True):
            records[i] = {**run_record(result, spec.metric_window), "controller": name}
    return records


def paper_point(params: Mapping) -> dict:
    """One closed-loop run of a paper study, for sweeps: what a grid point needs.

    params: ``study`` ("paper_simulation" or "paper_payload"), ``controller`` (default
    "controller1"), ``payload`` [kg] at the arm's tool frame, ``disturbance`` (a scale on
    the study's disturbance torque, default 1), ``duration`` [s] and ``window`` [s]
    (default: the study's, or half the duration). Returns the run's metrics record.
    """
    known = {"study", "controller", "payload", "disturbance", "duration", "window"}
    unknown = set(params) - known
    if unknown:
        raise ConfigError("params", sorted(unknown), f"unknown keys (valid: {sorted(known)})")
    name = params.get("study", "paper_simulation")
    if name not in STUDIES:
        raise ConfigError("study", name, f"must be one of {', '.join(STUDIES)}")
    spec = STUDIES[name]()
    window = params.get("window")
    spec = spec.with_duration(
        float(params.get("duration", spec.duration)), None if window is None else float(window)
    )
    point = {
        "controller": params.get("controller", "controller1"),
        "payload": params.get("payload", 0.0),
        "disturbance": params.get("disturbance", 1.0),
    }
    return run_point(spec, None, point)
