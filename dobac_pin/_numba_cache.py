"""Where numba keeps the package's compiled functions: one folder per version of the
compiled code, named by a fingerprint of its sources.

numba's on-disk cache (``cache=True``) checks only the source file a function is written
in. The library compiles functions into one another across files (a tick start in
``sim/_kernels.py`` has the controller's kernel of ``control/*.py`` compiled into it, and
every compiled function freezes the module-level constants it reads, such as the array
layouts' offsets), so an edit to one file, or an upgrade of the package, could leave
another file's cached machine code stale: a run would silently use the old kernel.
Keying the whole cache folder by the content of every module of the compiled layers
(:data:`COMPILED`) makes any such change a new folder, compiled afresh; the same sources
(a reinstall, another clone of the same commit) find their folder again.

The folder is ``$NUMBA_CACHE_DIR/dobac-pin/numba-<fingerprint>`` when the variable is
set, else ``$XDG_CACHE_HOME/dobac-pin/...`` (``~/.cache`` by default). It holds the
package's functions only: numba's ``CACHE_DIR`` points at it while the package defines
them (:func:`enter`, on this module's import, which ``dobac_pin`` makes first, and
:func:`leave` after its imports; numba binds a
function's cache place when it is decorated) and is given back after, so a user's own
``@njit(cache=True)`` functions cache where they would have. Each import marks its folder
used; versions beyond the :data:`KEEP` most recent that no process has used for
:data:`STALE_DAYS` days are removed. Where the folder cannot be made (no home, a
read-only file system), numba keeps its own places (``__pycache__`` beside the sources).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import time
from pathlib import Path

import numba

PACKAGE = Path(__file__).resolve().parent
#: The parts of the package whose code numba compiles (or whose constants it freezes).
COMPILED = ("_jit.py", "control", "sim", "plant", "model", "reference")
KEEP = 8  # cache versions always kept (checkouts, worktrees and an upgrade side by side)
STALE_DAYS = 7.0  # [days] unused for this long, a version beyond KEEP is removed
PREFIX = "numba-"


def _sources(path: Path) -> list[Path]:
    """The package's own modules under ``path``: regular ``.py`` files, not an editor's
    lock or backup (a dot file, a dangling link)."""
    if path.is_file():
        return [path]
    return sorted(
        f
        for f in path.rglob("*.py")
        if not f.name.startswith(".") and not f.is_symlink() and f.is_file()
    )


def fingerprint(root: Path = PACKAGE) -> str:
    """The SHA-256 (16 hex digits) of the paths and bytes of every module of the compiled
    parts of the package at ``root``."""
    digest = hashlib.sha256()
    for part in COMPILED:
        for file in _sources(root / part):
            digest.update(file.relative_to(root).as_posix().encode() + b"\0")
            digest.update(file.read_bytes() + b"\0")
    return digest.hexdigest()[:16]


def cache_root(environ=os.environ) -> Path:
    """The folder the versions live in (:mod:`dobac_pin._numba_cache`'s rule)."""
    if environ.get("NUMBA_CACHE_DIR"):
        return Path(environ["NUMBA_CACHE_DIR"]) / "dobac-pin"
    base = environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "dobac-pin"


def prune(root: Path, current: Path, keep: int = KEEP, stale_days: float = STALE_DAYS) -> None:
    """Remove the versions in ``root`` beyond the ``keep`` most recently used that none
    has used for ``stale_days`` days (``current`` always stays); a version another
    process removes or uses meanwhile is passed over."""
    used = []
    for path in root.glob(PREFIX + "*"):
        try:
            if path.is_dir() and path != current:
                used.append((path.stat().st_mtime, path))
        except OSError:
            continue
    used.sort(reverse=True)
    cutoff = time.time() - stale_days * 86400.0
    for mtime, old in used[max(keep - 1, 0) :]:
        if mtime < cutoff:
            shutil.rmtree(old, ignore_errors=True)


def _folder() -> Path | None:
    """This version's folder, made and marked used; None where it cannot be."""
    try:
        root = cache_root()
        folder = root / (PREFIX + fingerprint())
        folder.mkdir(parents=True, exist_ok=True)
        os.utime(folder)  # used now
    except (OSError, RuntimeError, KeyError):  # no home (RuntimeError), no user (KeyError)
        return None
    with contextlib.suppress(OSError):  # housekeeping: the folder is in use either way
        prune(root, folder)
    return folder


FOLDER = _folder()
_before: list = []


def enter() -> None:
    """Point numba's cache at :data:`FOLDER` while the package defines its functions."""
    _before.append(numba.config.CACHE_DIR)
    if FOLDER is not None:
        numba.config.CACHE_DIR = str(FOLDER)


def leave() -> None:
    """Give numba's cache setting back (after :func:`enter`)."""
    if _before:
        numba.config.CACHE_DIR = _before.pop()


enter()  # on import: ``dobac_pin`` imports this module first and leaves after its kernels
