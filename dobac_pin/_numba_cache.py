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
set, else ``$XDG_CACHE_HOME/dobac-pin/...`` (``~/.cache`` by default); the
:data:`KEEP` most recent versions are kept, older ones removed. Where the folder cannot
be written, numba falls back to its own places (``__pycache__`` beside the sources).
"""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path

import numba

PACKAGE = Path(__file__).resolve().parent
#: The parts of the package whose code numba compiles (or whose constants it freezes).
COMPILED = ("_jit.py", "control", "sim", "plant", "model", "reference")
KEEP = 3  # cache versions kept side by side (e.g. two checkouts and an upgrade)
PREFIX = "numba-"


def fingerprint(root: Path = PACKAGE) -> str:
    """The SHA-256 (16 hex digits) of the paths and bytes of every ``.py`` file of the
    compiled parts of the package at ``root``."""
    digest = hashlib.sha256()
    for part in COMPILED:
        path = root / part
        files = [path] if path.is_file() else sorted(path.rglob("*.py"))
        for file in files:
            digest.update(file.relative_to(root).as_posix().encode() + b"\0")
            digest.update(file.read_bytes() + b"\0")
    return digest.hexdigest()[:16]


def cache_root(environ=os.environ) -> Path:
    """The folder the versions live in (:mod:`dobac_pin._numba_cache`'s rule)."""
    if environ.get("NUMBA_CACHE_DIR"):
        return Path(environ["NUMBA_CACHE_DIR"]) / "dobac-pin"
    base = environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "dobac-pin"


def prune(root: Path, current: Path, keep: int = KEEP) -> None:
    """Remove all but the ``keep`` most recently used versions in ``root`` (``current``
    always stays)."""
    versions = [p for p in root.glob(PREFIX + "*") if p.is_dir() and p != current]
    versions.sort(key=lambda p: p.stat().st_mtime, reverse=True)
    for old in versions[max(keep - 1, 0) :]:
        shutil.rmtree(old, ignore_errors=True)


def install() -> Path | None:
    """Point numba's cache at this version's folder (before any compiled function of the
    package is defined); None, and numba's own places, if it cannot be made."""
    root = cache_root()
    folder = root / (PREFIX + fingerprint())
    try:
        new = not folder.is_dir()
        folder.mkdir(parents=True, exist_ok=True)
        os.utime(folder)  # most recently used
        if new:
            prune(root, folder)
    except OSError:
        return None
    numba.config.CACHE_DIR = str(folder)
    return folder


FOLDER = install()
