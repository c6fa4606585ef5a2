"""Checks shared by every configuration dataclass: numbers, per-joint vectors, integers.

Each check raises :class:`~dobac_pin.exceptions.ConfigError` naming the field, the value
and what is required, so that a bad value is refused where it is given.
"""

from __future__ import annotations

import math
import numbers
import os
import re
import tempfile
from pathlib import Path

import numpy as np

from .exceptions import ConfigError, shown

Vector = tuple[float, ...]


def is_bool(x) -> bool:
    return isinstance(x, bool | np.bool_)


def is_real(x) -> bool:
    """A real number (Python or NumPy), not a bool."""
    return isinstance(x, numbers.Real) and not is_bool(x)


def is_finite(x) -> bool:
    try:
        return math.isfinite(x)
    except OverflowError:  # an int beyond float range
        return False


def as_vector(name: str, value, positive: bool, allow_zero: bool = False) -> Vector:
    """``value`` (a number or a sequence of numbers) as a tuple of finite floats."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    if is_real(value):
        values: tuple = (value,)
    else:
        try:
            values = tuple(value)
        except TypeError:
            raise ConfigError(name, value, "must be a number or a sequence of numbers") from None
    if not values:
        raise ConfigError(name, value, "must hold at least one number")
    for x in values:
        if not is_real(x) or not is_finite(x):
            raise ConfigError(name, value, "every entry must be a finite number")
        if positive and (x < 0 or (x == 0 and not allow_zero)):
            raise ConfigError(
                name, value, "every entry must be > 0" + (" or 0" if allow_zero else "")
            )
    return tuple(float(x) for x in values)


def real_array(name: str, value) -> np.ndarray:
    """``value`` as a float array, or ConfigError naming ``name`` for what is not an array
    of real numbers (text, a mapping, complex or object entries: never cast silently)."""
    kind = np.asarray(value).dtype.kind if not isinstance(value, dict) else "O"
    if kind not in "biuf":  # bool, (unsigned) integers, floats
        raise ConfigError(
            name, f"a {type(value).__name__} of kind {kind!r}", "must be an array of real numbers"
        )
    return np.asarray(value, dtype=float)


def check_positive(name: str, value, allow_zero: bool = False) -> float:
    """``value`` as a finite float > 0 (or >= 0)."""
    ok = is_real(value) and is_finite(value)
    if not ok or value < 0 or (value == 0 and not allow_zero):
        raise ConfigError(
            name, value, "must be a finite number " + (">= 0" if allow_zero else "> 0")
        )
    return float(value)


def check_count(name: str, value, minimum: int = 1) -> int:
    """``value`` as an integer >= minimum (a bool is not an integer here)."""
    if not isinstance(value, numbers.Integral) or is_bool(value) or value < minimum:
        raise ConfigError(name, value, f"must be an integer >= {minimum}")
    return int(value)


def broadcast(values: Vector, n: int, name: str) -> list[float]:
    """A per-joint vector from a tuple of length 1 (broadcast) or n."""
    if len(values) == 1:
        return [values[0]] * n
    if len(values) != n:
        raise ConfigError(name, values, f"needs 1 or {n} entries (one per joint)")
    return list(values)


def check_finite_real(name: str, value) -> float:
    """``value`` as a finite float (any sign; a bool or a string is not a number)."""
    if not is_real(value) or not is_finite(value):
        raise ConfigError(name, value, "must be a finite number")
    return float(value)


# --------------------------------------------------------------------------- size budget

#: The environment variable that sets the memory budget of one allocation step, in bytes
#: (a plain number, or with a suffix: 512M, 8G, 1.5T).
MEMORY_ENV = "DOBAC_PIN_MAX_MEMORY"
#: The default budget: a quarter of the physical memory, at most 4 GiB.
DEFAULT_MEMORY_CAP = 4 * 2**30  # [bytes]
_SUFFIXES = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}


def _physical_memory() -> int | None:
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):  # pragma: no cover - not POSIX
        return None


def memory_budget() -> int:
    """The most memory [bytes] one run (or batch, or playback page) may allocate:
    ``$DOBAC_PIN_MAX_MEMORY`` if set, else a quarter of the physical memory, at most 4 GiB."""
    text = os.environ.get(MEMORY_ENV, "").strip()
    if text:
        match = re.fullmatch(r"([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([kKmMgGtT]?)i?[bB]?", text)
        value = float(match[1]) * _SUFFIXES[match[2].upper()] if match else math.nan
        if not (math.isfinite(value) and value > 0):
            raise ConfigError(MEMORY_ENV, text, "must be a size in bytes > 0 (e.g. 2G, 512M)")
        return int(value)
    physical = _physical_memory()
    return min(DEFAULT_MEMORY_CAP, physical // 4) if physical else DEFAULT_MEMORY_CAP


def format_bytes(n: float) -> str:
    """A size for a message: 1.5 GB, 320 MB, 12 kB (powers of 1000)."""
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if abs(n) >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n:.0f} B"


class SizeLimitError(ConfigError):
    """What a run would allocate exceeds the memory budget (:func:`memory_budget`)."""

    def __init__(self, what: str, nbytes: float, budget: int, remedy: str) -> None:
        self.nbytes = float(nbytes)
        self.budget = int(budget)
        self.remedy = remedy
        ConfigError.__init__(
            self,
            what,
            f"{format_bytes(nbytes)} of memory",
            f"over the budget of {format_bytes(budget)} ({MEMORY_ENV}); {remedy}",
        )
        self.args = (
            f"{what} would need {format_bytes(nbytes)} of memory, over the budget of "
            f"{format_bytes(budget)} (set {MEMORY_ENV} to change it): {remedy}",
        )

    def __str__(self) -> str:
        return str(self.args[0])

    def __reduce__(self):
        return type(self), (self.field, self.nbytes, self.budget, self.remedy)


def check_allocation(what: str, nbytes: float, remedy: str) -> None:
    """Refuse, before anything is allocated, a step that would need ``nbytes`` of memory
    beyond :func:`memory_budget`: a :class:`SizeLimitError` naming ``what``, the size and
    ``remedy`` (how to get under the budget). ``nbytes`` may be a float (it may not fit an
    int64: 1e12 s at 1e-10 s per tick)."""
    if not (nbytes <= memory_budget()):  # NaN too
        raise SizeLimitError(what, nbytes, memory_budget(), remedy)


#: The environment variable that sets the most integrator steps one run may take.
STEPS_ENV = "DOBAC_PIN_MAX_STEPS"
#: The default: 1e9 steps (hours of a small arm's RK4; the paper's 40 s run takes 8e4).
DEFAULT_MAX_STEPS = 10**9


def check_work(what: str, steps: float, remedy: str) -> None:
    """Refuse (:class:`ConfigError` naming ``what``) a run of more than
    ``$DOBAC_PIN_MAX_STEPS`` (default :data:`DEFAULT_MAX_STEPS`) integrator steps, which
    would occupy the machine for hours whatever memory it takes."""
    text = os.environ.get(STEPS_ENV, "").strip()
    try:
        limit = float(text) if text else float(DEFAULT_MAX_STEPS)
    except ValueError:
        limit = math.nan
    if not (math.isfinite(limit) and limit >= 1):
        raise ConfigError(STEPS_ENV, text, "must be a number of steps >= 1 (e.g. 1e9)")
    if not steps <= limit:
        raise WorkLimitError(what, steps, limit, remedy)


class WorkLimitError(ConfigError):
    """A run (or its episodes) would take more integrator steps than the work limit
    (:func:`check_work`)."""

    def __init__(self, what: str, steps: float, limit: float, remedy: str) -> None:
        self.steps, self.limit, self.remedy = float(steps), float(limit), remedy
        ConfigError.__init__(
            self,
            what,
            f"{steps:.4g} integrator steps",
            f"over the limit of {limit:.4g} ({STEPS_ENV}); {remedy}",
        )
        self.args = (
            f"{what} would take {steps:.4g} integrator steps, over the limit of {limit:.4g} "
            f"(set {STEPS_ENV} to change it): {remedy}",
        )

    def __str__(self) -> str:
        return str(self.args[0])

    def __reduce__(self):
        return type(self), (self.field, self.steps, self.limit, self.remedy)


# --------------------------------------------------------------------------- output paths


def check_writable(name: str, path, folder: bool = False) -> None:
    """Refuse (ConfigError naming ``name``) an output path that cannot be written, before
    anything runs, leaving nothing behind: ``path`` (a file, or a folder when ``folder``)
    must be of that kind if it exists, and its nearest existing folder must take a new file
    (probed with a temporary file, removed at once: permissions alone do not say it for
    root or a read-only file system)."""
    path = Path(path)
    if path.exists():
        if folder and not path.is_dir():
            raise ConfigError(name, str(path), "is a file, not a folder")
        if not folder and path.is_dir():
            raise ConfigError(name, str(path), "is a folder, not a file")
    parent = path if folder and path.is_dir() else path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise ConfigError(
            name, str(path), f"cannot be written: {shown(parent)} is a file, not a folder"
        )
    try:
        fd, probe = tempfile.mkstemp(prefix=".dobac-pin-write-test", dir=parent)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        reason = f"cannot be written ({exc.strerror or exc} in {shown(parent)})"
        raise ConfigError(name, str(path), reason) from None
    if path.is_file() and not os.access(path, os.W_OK):
        raise ConfigError(name, str(path), "cannot be written (the file is read-only)")


#: An output or input path of a command: (the option that gives it, the path, what it is).
PathRole = tuple[str, "str | os.PathLike", str]

_CASE_FOLDS: dict[tuple[int, int], bool] = {}


def _case_insensitive(folder: Path, st: os.stat_result) -> bool:
    """Whether the file system of ``folder`` (an existing folder) folds case: probed once
    per folder with a temporary file (False where none can be made: nothing is written
    there then)."""
    key = (st.st_dev, st.st_ino)
    if key not in _CASE_FOLDS:
        try:
            fd, probe = tempfile.mkstemp(prefix=".dobac-pin-case-probe-", dir=folder)
        except OSError:
            return False
        os.close(fd)
        try:
            name = Path(probe).name
            _CASE_FOLDS[key] = (folder / name.upper()).exists()
        finally:
            os.unlink(probe)
    return _CASE_FOLDS[key]


def file_identity(path) -> tuple:
    """What tells two paths of one file apart from two files, whether the file exists or
    is yet to be written: an existing file's (device, inode), which two names of it share
    (a symlink, a hard link, ``..``, the case on a case-folding file system); a file to
    be made, its nearest existing folder's (device, inode) and the rest of the path after
    symlinks are resolved (case-folded where that folder's file system folds case)."""
    real = Path(os.path.realpath(os.path.abspath(os.fspath(path))))
    try:
        st = real.stat()
        return ("file", st.st_dev, st.st_ino)
    except OSError:
        pass
    rest: list[str] = []
    folder = real
    while True:
        rest.append(folder.name)
        folder = folder.parent
        try:
            st = folder.stat()
            break
        except OSError:
            if folder == folder.parent:
                return ("path", str(real))
    names = tuple(reversed(rest))
    if _case_insensitive(folder, st):
        names = tuple(n.casefold() for n in names)
    return ("new", st.st_dev, st.st_ino, names)


def check_new(outputs: list[PathRole], option: str, force: bool) -> None:
    """Refuse (ConfigError) an output of ``option`` (a file outside the run's own folder:
    ``--html FILE``) that exists already, unless ``force``: the same rule as ``--out``
    and ``--save-state``, so that no unrelated file is replaced silently."""
    for given, path, what in outputs:
        if given == option and not force and os.path.lexists(path):
            raise ConfigError(
                option,
                os.fspath(path),
                f"exists ({what} would replace it): pass --force to replace it, "
                "or give another path",
            )


def check_paths(outputs: list[PathRole], inputs: list[PathRole] = ()) -> None:
    """Before anything runs (every command: simulate, paper, sweep, arena, play): refuse
    (ConfigError naming the output's option) an output path that is one of the command's
    inputs (``--html mine.urdf`` with ``--robot mine.urdf``: the input would be lost) or
    another of its outputs (``--html OUT/metrics.json``: one would replace the other),
    judged by :func:`file_identity` (symlinks, hard links, ``..`` and a case-folding file
    system's case resolved). ``outputs`` and ``inputs``: (option, path, what it is) each;
    an input of None is skipped."""
    read = {}
    for option, path, what in inputs:
        if path is not None:
            read.setdefault(file_identity(path), (option, what))
    written: dict[tuple, tuple[str, str]] = {}
    for option, path, what in outputs:
        key = file_identity(path)
        if key in read:
            source, kind = read[key]
            raise ConfigError(
                option,
                os.fspath(path),
                f"is the run's input {source} ({kind}): the output ({what}) would "
                "overwrite it; give the output another path",
            )
        if key in written and written[key] != (option, what):
            other, kind = written[key]
            raise ConfigError(
                option,
                os.fspath(path),
                f"is where the run also writes {kind} ({other}): {what} and {kind} would "
                "replace each other; give each output its own path",
            )
        written[key] = (option, what)
