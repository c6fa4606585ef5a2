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
import json
import multiprocessing
import traceback
from collections.abc import Callable, Iterable, Mapping
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from dataclasses import replace
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..exceptions import ConfigError, DivergenceError
from ..io import write_atomic
from ..model.arm import Arm
from ..plant.config import Payload
from ..progress import ProgressBar
from ..sim.metrics import run_record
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
        return {"error": value["error"], **({"divergence": value["divergence"]}
                                            if "divergence" in value else {})}  # fmt: skip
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


def _context():
    """How the default pool starts its workers: from a clean server process where the
    platform has one (forkserver), never by forking this one, whose numba threads (from a
    batched rollout run here before) a forked worker would inherit in a broken state."""
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")


def read_records(path: str | Path) -> dict[str, dict]:
    """The records already in a sweep file, by parameter key (a damaged line is dropped)."""
    path = Path(path)
    done: dict[str, dict] = {}
    if not path.exists():
        return done
    if not path.is_file():
        raise ConfigError("out", str(path), "is not a file")
    for line in path.read_text().splitlines():
        try:
            rec = json.loads(line)
            done[rec["key"]] = rec
        except (ValueError, KeyError, TypeError):
            continue
    return done


def _write(path: Path, records: Iterable[dict]) -> None:
    text = "".join(json.dumps(r, sort_keys=True) + "\n" for r in records)
    write_atomic(path, lambda f: f.write(text), mode="w")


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
) -> list[dict]:
    """Run ``fn`` on every parameter set; one record per set, in input order.

    ``executor``: any concurrent.futures.Executor (default: a process pool of
    ``max_workers``, shut down at the end). ``out``: the JSON-lines file to stream to and
    resume from; records there (errors too, unless ``retry_errors``) are not run again.
    ``batch_fn`` (with ``chunk_size`` > 1): a function running a list of sets at once (a
    batched rollout, :mod:`dobac_pin.sim.batch`), given chunks of that size; a chunk whose
    batch fails runs set by set through ``fn``, so one bad set stays one error record.
    """
    if not (isinstance(chunk_size, int) and chunk_size >= 1):
        raise ConfigError("chunk_size", chunk_size, "must be a positive integer")
    sets = [dict(p) for p in params]
    keys = [params_key(p) for p in sets]
    path = Path(out) if out is not None else None
    done = read_records(path) if path is not None else {}
    if retry_errors:
        done = {k: r for k, r in done.items() if "error" not in r}
    todo = {}
    for key, p in zip(keys, sets, strict=True):
        if key not in done and key not in todo:
            todo[key] = p
    bar = ProgressBar("sweep", enabled=progress)
    total = len(set(keys))
    finished = len(set(keys) & set(done))
    if todo:
        own = executor is None
        pool = executor or ProcessPoolExecutor(max_workers=max_workers, mp_context=_context())
        try:
            items = list(todo.items())
            size = chunk_size if batch_fn is not None else 1
            chunks = [items[i : i + size] for i in range(0, len(items), size)]
            futures = {
                pool.submit(_call_chunk, fn, batch_fn, [p for _, p in chunk]): chunk
                for chunk in chunks
            }
            for future in as_completed(futures):
                chunk = futures[future]
                try:
                    outcomes = future.result()
                except Exception as exc:  # noqa: BLE001 - the worker itself died
                    outcomes = [{"error": f"{type(exc).__name__}: {exc}"}] * len(chunk)
                for (key, p), outcome in zip(chunk, outcomes, strict=True):
                    done[key] = {"key": key, "params": _jsonable(p), **outcome}
                finished += len(chunk)
                if path is not None:
                    _write(path, done.values())
                bar(finished, total)
        finally:
            if own:
                pool.shutdown(wait=True, cancel_futures=True)
    else:
        bar(total, total)
    return [{k: v for k, v in done[key].items() if k != "key"} for key in keys]


# --------------------------------------------------------------------------- grid points

GRID_NAMES = ("payload", "disturbance")


def point_spec(spec: RunSpec, arm: Arm, point: Mapping, payload_frame: str | None = None) -> RunSpec:
    """The specification of a grid point: ``payload`` [kg] at ``payload_frame`` (default:
    the arm's tool frame), ``disturbance`` a scale on the plant's disturbance torque,
    ``controller`` the one controller to run."""
    plant = spec.plant
    unknown = set(point) - {"controller", *GRID_NAMES}
    if unknown or "controller" not in point:
        raise ConfigError("point", dict(point), f"takes controller and {', '.join(GRID_NAMES)}")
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
            raise ConfigError("disturbance", scale, "scales the plant's disturbance, and it has none")
        plant = replace(plant, disturbance=plant.disturbance.scaled(scale))
    return spec.replace(plant=plant, controllers=(point["controller"],))


@lru_cache(maxsize=8)
def _cached_arm(source: ArmSource) -> Arm:
    return source.load()


def _arm(source: ArmSource | None) -> Arm:
    """The arm of a sweep, loaded once per worker process."""
    if source is None:
        raise ConfigError("spec.arm", None, "a sweep's run specification must name its arm "
                          "(RunSpec(arm=ArmSource(...)), as defaults_for(arm, source) does)")  # fmt: skip
    return _cached_arm(source)


def run_point(spec: RunSpec, payload_frame: str | None, point: Mapping) -> dict:
    """One grid point (a worker's job): the point's run of ``spec``, its metrics record."""
    arm = _arm(spec.arm)
    outcome = run(point_spec(spec, arm, point, payload_frame), arm=arm)
    return outcome.records[point["controller"]]


def run_points(spec: RunSpec, payload_frame: str | None, points: list[Mapping]) -> list[dict]:
    """Several grid points as batched rollouts, one per controller (the same records as
    :func:`run_point` gives, in the order of ``points``)."""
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
    spec = spec.with_duration(float(params.get("duration", spec.duration)),
                              None if window is None else float(window))  # fmt: skip
    point = {"controller": params.get("controller", "controller1"),
             "payload": params.get("payload", 0.0), "disturbance": params.get("disturbance", 1.0)}  # fmt: skip
    return run_point(spec, None, point)
