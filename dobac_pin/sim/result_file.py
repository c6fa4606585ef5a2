"""The result file (``.npz``): what it holds, the check of all of it before use, the writer.

A result file is a NumPy ``.npz`` archive (a zip, deflate-compressed since 0.3; numpy
reads either) holding one array per series of :class:`~dobac_pin.sim.SimulationResult`
(:data:`ARRAYS`) and ``header``, a JSON object with ``format``, ``controller``,
``robot``, ``dt`` [s] (between stored samples), ``joint_names``, ``meta`` and
``divergence``. No array may be an object array (pickles are refused). A run that kept
what its controller measured also stores ``q_m`` and ``v_m`` (:data:`OPTIONAL`: both or
neither; files without them load as before).

:func:`read` checks the whole file against that layout (the header's fields and their
types, every array's dtype and shape against ``t`` and the arm's nq, nv, the finiteness
of the series) before anything uses it, and raises
:class:`~dobac_pin.exceptions.ResultFileError` saying what is wrong.
"""

from __future__ import annotations

import json
import numbers
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from .._validation import is_bool, is_finite, is_real
from ..exceptions import ResultFileError, shown
from ..io import FileProblem, NpyMember, npz_members, read_checked, write_atomic

FORMAT = 3  # of the saved file (1: before 0.2, the tracking error stored as "e"; 2: no "u")
FORMATS = (1, 2, 3)  # the formats this version reads

# Every stored series and its columns: "nq", "nv", or None for a 1-D series.
COLUMNS = {
    "t": None,
    "q": "nq",
    "v": "nv",
    "tau": "nv",
    "u": "nv",
    "q_ref": "nq",
    "s_ref": "nv",
    "v_ref": "nv",
    "a_ref": "nv",
    "z1": "nv",
    "lumped_true": "nv",
    "lumped_hat": "nv",
    "f_hat": "nv",
    "xi_hat": "nv",
    "value": None,
    "wa_norm": None,
    "wc_norm": None,
    "saturated": None,
    "q_m": "nq",
    "v_m": "nv",
}
# What the controller measured (SimOptions keep_measured): stored when the run kept it.
OPTIONAL = ("q_m", "v_m")
ARRAYS = tuple(n for n in COLUMNS if n not in OPTIONAL)  # every file stores these
BOOLEAN = ("saturated",)


def _is_count(x, minimum: int) -> bool:
    return isinstance(x, numbers.Integral) and not is_bool(x) and x >= minimum


def _is_strings(x) -> bool:
    return isinstance(x, list) and all(isinstance(s, str) for s in x)


# The header's fields, each as (what it must be, its check).
_STR = ("a string", lambda x: isinstance(x, str))
_REAL = ("a number", is_real)
_POSITIVE = ("a finite number > 0", lambda x: is_real(x) and is_finite(x) and x > 0)
_COUNT = ("an integer >= 1", lambda x: _is_count(x, 1))
_NATURAL = ("an integer >= 0", lambda x: _is_count(x, 0))
_STRINGS = ("a list of strings", _is_strings)
_OBJECT = ("a JSON object", lambda x: isinstance(x, dict))
HEADER = {
    "controller": _STR,
    "robot": _STR,
    "dt": _POSITIVE,
    "joint_names": _STRINGS,
    "meta": _OBJECT,
}
# The entries of meta that the library reads (others are the user's and kept as they are).
META = {
    "duration": _POSITIVE,
    "control_dt": _POSITIVE,
    "ticks": _NATURAL,
    "record_every": _COUNT,
    "saved_every": _COUNT,
    "robot": _STR,
    "robot_source": _STR,
    "lock": _STRINGS,
    "package_dirs": _STRINGS,
    "study": _STR,
    "reference": _STR,
    "t0": _REAL,
}
DIVERGENCE = {"time": _REAL, "joint": _STR, "quantity": _STR, "value": _REAL}


def _check_fields(where: str, record: Mapping, schema: dict, required: bool) -> None:
    for key, (kind, ok) in schema.items():
        if key not in record:
            if required:
                raise _Bad(f"its {where} has no {shown(key)}")
            continue
        if not ok(record[key]):
            raise _Bad(f"its {where}'s {shown(key)} is {shown(record[key])}, not {kind}")


class _Bad(FileProblem):
    """What is wrong with a file (turned into a ResultFileError naming the file)."""


def check_header(header) -> dict:
    """``header`` (the decoded JSON) if it has the layout of :data:`FORMATS`, else _Bad."""
    if not isinstance(header, dict):
        raise _Bad(f"its header is a JSON {type(header).__name__}, not an object")
    version = header.get("format")
    if not (isinstance(version, int) and not is_bool(version)):
        raise _Bad(f"its header's 'format' is {shown(version)}, not a format number")
    if version not in FORMATS:
        hint = " (upgrade dobac-pin)" if version > FORMAT else ""
        raise _Bad(
            f"it has format {version}; this dobac_pin reads formats "
            f"{FORMATS[0]} to {FORMATS[-1]}{hint}"
        )
    _check_fields("header", header, HEADER, required=True)
    _check_fields("meta", header["meta"], META, required=False)
    divergence = header.get("divergence")
    if divergence is not None:
        if not isinstance(divergence, dict):
            raise _Bad(f"its header's 'divergence' is {shown(divergence)}, not null or an object")
        _check_fields("divergence record", divergence, DIVERGENCE, required=True)
    return header


def check_layout(arrays: Mapping, header: dict) -> None:
    """Dtypes and shapes of every series against ``t``, nq and nv, and the joint names
    against nv: ``arrays`` may be the arrays or what the archive's ``.npy`` headers
    declare of them (:func:`~dobac_pin.io.npz_members`), anything with ``shape`` and
    ``dtype``, so that a file is judged before a byte of its data is read. A series a file
    of its format does not store (``u`` before format 3) is not among ``arrays``."""
    for name in (n for n in COLUMNS if n in arrays):
        a = arrays[name]
        kind, what = ("b", "bool") if name in BOOLEAN else ("f", "float")
        if a.dtype.kind != kind:
            raise _Bad(f"its {shown(name)} has dtype {a.dtype}, not {what}")
    t, q, v = arrays["t"], arrays["q"], arrays["v"]
    if len(t.shape) != 1 or t.shape[0] == 0:
        raise _Bad(f"its 't' has shape {t.shape}, not (n,) with n >= 1")
    n = t.shape[0]
    for name, what in (("q", "nq"), ("v", "nv")):
        shape = arrays[name].shape
        if len(shape) != 2 or shape[0] != n or shape[1] == 0:
            raise _Bad(f"its {shown(name)} has shape {shape}, not (n, {what}) with n = {n} samples")
    sizes = {"nq": q.shape[1], "nv": v.shape[1]}
    if sizes["nq"] < sizes["nv"]:
        raise _Bad(f"its q has {sizes['nq']} columns, fewer than the {sizes['nv']} of v")
    for name, cols in COLUMNS.items():
        if name not in arrays:
            continue
        want = (n,) if cols is None else (n, sizes[cols])
        if tuple(arrays[name].shape) != want:
            raise _Bad(
                f"its {shown(name)} has shape {arrays[name].shape}, not {want}"
                + ("" if cols is None else f" (n, {cols})")
            )
    if len(header["joint_names"]) != sizes["nv"]:
        raise _Bad(f"it names {len(header['joint_names'])} joints for nv = {sizes['nv']}")


def check_arrays(arrays: Mapping[str, np.ndarray], header: dict) -> None:
    """:func:`check_layout`, then ``t`` increasing at the spacing ``dt`` and every float
    series finite (but the last sample of a diverged run)."""
    for name in ARRAYS:
        if not isinstance(arrays[name], np.ndarray):
            raise _Bad(f"its {shown(name)} is not an array")
    check_layout(arrays, header)
    t = arrays["t"]
    n = len(t)
    if not np.all(np.isfinite(t)):
        raise _Bad("its times 't' are not all finite")
    dt = float(header["dt"])
    if n > 1 and np.max(np.abs(np.diff(t) - dt)) > 1e-6 * dt:
        raise _Bad(f"its samples 't' are not spaced by its dt = {dt:g} s")
    head = n - 1 if header.get("divergence") is not None else n  # a run ends where it diverged
    if sum(name in arrays for name in OPTIONAL) == 1:
        raise _Bad("it stores one of q_m and v_m without the other")
    for name in (*ARRAYS, *(n for n in OPTIONAL if n in arrays)):
        if name not in BOOLEAN and not np.all(np.isfinite(arrays[name][:head])):
            k = int(np.argwhere(~np.isfinite(arrays[name][:head]))[0][0])
            raise _Bad(f"its {shown(name)} is not finite at t = {t[k]:g} s (sample {k})")


def _stored_names(header: dict) -> dict[str, str]:
    """The array name in the file of each series it stores (format 1 called the tracking
    error e; formats 1 and 2 did not store the command u)."""
    version = header["format"]
    return {
        n: ("e" if n == "z1" and version == 1 else n)
        for n in ARRAYS
        if not (n == "u" and version < 3)
    }


def _open(path: Path):
    if path.stat().st_size == 0:
        raise _Bad("the file is empty (0 bytes)")
    try:
        z = np.load(path, allow_pickle=False)
    except ValueError as exc:  # numpy takes what is neither zip nor .npy for a pickle
        if "Object arrays" in str(exc):
            raise _Bad("it holds an object array (pickled), which dobac_pin never loads") from None
        raise _Bad("it is neither an .npz archive nor an .npy array") from None
    if not isinstance(z, np.lib.npyio.NpzFile):
        raise _Bad("it holds a single array (an .npy file), not the arrays of a result (.npz)")
    return z


def _member(z, name: str):
    try:
        return z[name]
    except ValueError as exc:
        if "Object arrays" in str(exc):
            raise _Bad(
                f"its {shown(name)} is an object array (pickled), which is refused"
            ) from None
        raise _Bad(f"its {shown(name)} cannot be read ({exc})") from None


#: The most bytes a result's header (its JSON text, as numpy stores it) may have.
MAX_HEADER_BYTES = 64 * 2**20


def _header(z, members: Mapping[str, NpyMember]) -> dict:
    files = list(z.files)
    if "header" not in files:
        held = ", ".join(map(shown, files[:8])) + (", ..." if len(files) > 8 else "")
        raise _Bad(f"it has no header (it holds: {held or 'nothing'})")
    declared = members.get("header")
    if declared is None:
        raise _Bad("its header is not an .npy array")
    if declared.nbytes > MAX_HEADER_BYTES or declared.shape != ():
        raise _Bad(
            f"its header is {declared.dtype} of shape {declared.shape} ({declared.nbytes:,} "
            f"bytes), not one JSON text of at most {MAX_HEADER_BYTES >> 20} MiB"
        )
    raw = _member(z, "header")
    if not (isinstance(raw, np.ndarray) and raw.ndim == 0 and raw.dtype.kind == "U"):
        raise _Bad("its header is not a JSON text")
    try:
        return check_header(json.loads(str(raw)))
    except ValueError as exc:
        raise _Bad(f"its header is not valid JSON ({exc})") from None


def _read(path: Path, arrays: bool = True) -> tuple[dict, dict]:
    with _open(path) as z:
        members = npz_members(path)  # the zip's sizes and the .npy headers, no data
        header = _header(z, members)
        if not arrays:
            return header, {}
        files = list(z.files)
        names = _stored_names(header)
        names.update({n: n for n in OPTIONAL if n in files})
        missing = [stored for stored in names.values() if stored not in files]
        if missing:
            raise _Bad(f"it misses the arrays {', '.join(missing)}")
        check_layout({name: members[stored] for name, stored in names.items()}, header)
        arrays = {name: _member(z, stored) for name, stored in names.items()}
    if "u" not in arrays:  # formats 1 and 2: the command was not stored, the applied torque was
        arrays["u"] = arrays["tau"].copy()
    check_arrays(arrays, header)
    return header, arrays


def read(path: str | Path, arrays: bool = True) -> tuple[dict, dict[str, np.ndarray]]:
    """The checked header and arrays of the result file at ``path`` (``arrays`` False:
    the header alone, and no arrays); a :class:`ResultFileError` saying what is wrong
    with it otherwise."""
    return read_checked(
        path,
        lambda p: _read(p, arrays),
        ResultFileError,
        "no result file at this path",
        "give a .npz written by dobac-pin simulate",
    )


def write(
    path: str | Path,
    header: dict,
    arrays: Mapping[str, np.ndarray],
    refuse: Callable[[str], Exception],
) -> Path:
    """Check ``header`` and ``arrays`` as :func:`read` would (``refuse(reason)`` is raised
    otherwise: nothing is written), then write them, compressed, atomically."""
    try:
        text = json.dumps(header)
        check_arrays(arrays, check_header(json.loads(text)))
    except _Bad as exc:
        raise refuse(str(exc)) from None
    except (TypeError, ValueError) as exc:  # meta holding what JSON cannot
        raise refuse(f"its header cannot be written as JSON ({exc})") from None
    return write_atomic(path, lambda f: np.savez_compressed(f, header=text, **arrays))
