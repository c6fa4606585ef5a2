"""Atomic file writes (a temporary file in the same folder, then a rename), and reading a
file of the library's own with every way it can fail as one error."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import sys
import tempfile
import zipfile
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

import numpy as np

from ._validation import format_bytes, memory_budget
from .exceptions import ConfigError, DobacError, FileFormatError, shown

T = TypeVar("T")


class FileProblem(Exception):
    """What is wrong with a file, raised by a reader (:func:`read_checked` turns it into
    the file kind's :class:`~dobac_pin.exceptions.FileFormatError`, naming the file)."""


def read_checked(
    path: str | Path,
    read: Callable[[Path], T],
    error: type[FileFormatError],
    missing: str,
    hint: str,
) -> T:
    """``read(path)``, every way it can fail raised as one ``error(path, reason)``: no such
    file (``missing``, then ``hint``: what to give instead), a folder, a
    :class:`FileProblem` the reader raised, an OS error, or a damaged archive (any other
    exception: zipfile's, zlib's, EOF and numpy's own errors)."""
    path = Path(path)
    if not path.is_file():
        what = "it is a folder" if path.is_dir() else missing
        raise error(path, f"{what} ({hint})")
    try:
        return read(path)
    except FileProblem as exc:
        raise error(path, str(exc)) from None
    except DobacError:  # the reader's own verdict (a state of another controller...)
        raise
    except OSError as exc:
        raise error(path, f"it cannot be read ({exc.strerror or exc})") from None
    except Exception as exc:
        raise error(path, f"it is damaged ({type(exc).__name__}: {exc})") from None


@dataclass(frozen=True)
class NpyMember:
    """One array of an ``.npz`` archive as its ``.npy`` header declares it, read without
    its data: ``shape``, ``dtype`` and ``nbytes`` (its size once read [bytes])."""

    shape: tuple[int, ...]
    dtype: np.dtype
    nbytes: int


#: The most members an archive of the library's may hold (a result has 18, a state ~30).
MAX_NPZ_MEMBERS = 1000
#: The most bytes an ``.npy`` header may have (numpy's own default limit).
MAX_NPY_HEADER = 10_000


def npz_members(path: str | Path) -> dict[str, NpyMember]:
    """Every array of the ``.npz`` archive at ``path`` (by name, without ``.npy``) as its
    header declares it, read from the zip's directory and the ``.npy`` headers only: no
    byte of data is decompressed (a member that is no ``.npy`` file is left out).

    Raises :class:`FileProblem` for what is not such an archive or does not add up,
    before anything is read: an object (pickled) array, a header whose shape and dtype
    disagree with the member's uncompressed size (``ZipInfo.file_size``), more than
    :data:`MAX_NPZ_MEMBERS` members, or members whose uncompressed sizes together exceed
    the memory budget (:func:`~dobac_pin._validation.memory_budget`: an archive that
    expands, a "zip bomb", is refused before it expands)."""
    if not zipfile.is_zipfile(path):
        raise FileProblem("it is not an .npz archive")
    members: dict[str, NpyMember] = {}
    with zipfile.ZipFile(path) as z:
        infos = z.infolist()
        if len(infos) > MAX_NPZ_MEMBERS:
            raise FileProblem(f"it holds {len(infos)} members, more than {MAX_NPZ_MEMBERS}")
        total = sum(info.file_size for info in infos)
        budget = memory_budget()
        if total > budget:
            raise FileProblem(
                f"its arrays would take {format_bytes(total)} once read, over the memory "
                f"budget of {format_bytes(budget)} (DOBAC_PIN_MAX_MEMORY)"
            )
        for info in infos:
            if not info.filename.endswith(".npy") or info.is_dir():
                continue  # not an array (counted in the sizes; no reader asks for it)
            name = info.filename.removesuffix(".npy")
            with z.open(info) as f:
                try:
                    version = np.lib.format.read_magic(f)
                    if version == (1, 0):
                        header = np.lib.format.read_array_header_1_0(f, MAX_NPY_HEADER)
                    elif version == (2, 0):
                        header = np.lib.format.read_array_header_2_0(f, MAX_NPY_HEADER)
                    else:
                        raise ValueError(f"version {version} of the .npy format")
                except ValueError as exc:
                    reason = f"its {shown(name)} has no readable .npy header ({exc})"
                    raise FileProblem(reason) from None
                offset = f.tell()
            shape, _, dtype = header
            if dtype.hasobject:
                raise FileProblem(
                    f"its {shown(name)} is an object array (pickled), which dobac_pin never loads"
                )
            nbytes = int(np.prod(shape, dtype=object)) * dtype.itemsize
            if offset + nbytes != info.file_size:
                raise FileProblem(
                    f"its {shown(name)} declares {dtype} of shape {shape} ({nbytes:,} bytes) "
                    f"but holds {info.file_size - offset:,} bytes of data"
                )
            members[name] = NpyMember(tuple(shape), dtype, nbytes)
    return members


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_atomic(path: str | Path, write: Callable[[object], None], mode: str = "wb") -> Path:
    """Call ``write(fileobj)`` on a temporary file beside ``path``, then rename it into place.

    A reader never sees a half-written file; an interrupted write leaves no file.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, mode) as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual mode
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_json(path: str | Path, obj) -> Path:
    return write_atomic(path, lambda f: f.write(json.dumps(obj, indent=2) + "\n"), mode="w")


def prepare_out_dir(out: str | Path, force: bool = False, name: str = "--out") -> Path:
    """Make sure ``out`` is a writable folder that holds no earlier results (unless
    ``force``): refused with a ConfigError naming ``name`` before anything runs."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ConfigError(name, str(out), "is a file, not a folder")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise ConfigError(name, str(out), "exists and is not empty (pass --force to write into it)")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".dobac-pin-write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise ConfigError(name, str(out), f"is not writable ({exc.strerror})") from None
    return out


@contextlib.contextmanager
def output_folder(
    out: str | Path,
    force: bool = False,
    name: str = "--out",
    files: Iterable[str | Path] = (),
    label: str = "output",
):
    """:func:`prepare_out_dir`, for a command that writes into ``out``: if the command
    ends by an exception (an error, Ctrl-C, SIGTERM), what it had added to the folder is
    removed (and the folder, if it made it), so that no half set of outputs stays; what
    it had overwritten of an earlier run's (``force``) cannot be restored, and it says so.
    ``files``: outputs the command writes outside ``out`` (``label`` names them), treated
    alike: removed if it created them, named if it overwrote them."""
    out = Path(out)
    existed = out.exists()
    before = set(out.iterdir()) if out.is_dir() else set()
    stamps = {p: _stamp(p) for p in before}
    outside = {Path(p): _stamp(Path(p)) for p in files}
    prepare_out_dir(out, force, name)
    try:
        yield out
    except BaseException:
        added = sorted(set(out.iterdir()) - before) if out.is_dir() else []
        for p in added:
            with contextlib.suppress(OSError):
                shutil.rmtree(p) if p.is_dir() and not p.is_symlink() else p.unlink()
        if not existed:
            with contextlib.suppress(OSError):
                out.rmdir()
        if added:
            print(
                f"dobac-pin: stopped: removed the {len(added)} files it had written to "
                f"{shown(out)}",
                file=sys.stderr,
            )
        overwritten = sorted(p.name for p, stamp in stamps.items() if _stamp(p) != stamp)
        if overwritten:
            names = ", ".join(overwritten[:4]) + (", ..." if len(overwritten) > 4 else "")
            print(
                f"dobac-pin: stopped: {shown(out)} now mixes {len(overwritten)} files of this run "
                f"({names}) with the earlier run's: run again, or clear it",
                file=sys.stderr,
            )
        created = [p for p, stamp in outside.items() if stamp is None and _stamp(p) is not None]
        for p in created:
            with contextlib.suppress(OSError):
                p.unlink()
        if created:
            print(
                f"dobac-pin: stopped: removed the {len(created)} {label} file(s) it had written",
                file=sys.stderr,
            )
        rewritten = [
            str(p) for p, stamp in outside.items() if stamp is not None and _stamp(p) != stamp
        ]
        if rewritten:
            print(
                f"dobac-pin: stopped: {', '.join(map(shown, rewritten))} now hold(s) this "
                "stopped run's "
                f"{label} file(s), not the earlier one's",
                file=sys.stderr,
            )
        raise


def _stamp(path: Path) -> tuple[int, int] | None:
    """A file's (size, mtime in ns), None once it is gone: what tells it was rewritten."""
    try:
        st = path.stat()
    except OSError:
        return None
    return st.st_size, st.st_mtime_ns
