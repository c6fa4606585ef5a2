"""numba's cache folder: one per version of the compiled code, so that a kernel changed
in one file never leaves another file's compiled caller stale (numba itself checks only
the file a function is written in)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numba

from dobac_pin import _numba_cache as cache

ROOT = Path(__file__).resolve().parents[1]


def tree(tmp_path: Path) -> Path:
    """A copy of the package's sources (no caches)."""
    copy = tmp_path / "dobac_pin"
    shutil.copytree(cache.PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    return copy


def test_the_fingerprint_follows_every_compiled_module_and_nothing_else(tmp_path):
    copy = tree(tmp_path)
    before = cache.fingerprint(copy)
    assert before == cache.fingerprint(cache.PACKAGE)  # the same sources, the same folder
    (copy / "viz" / "plots.py").write_text("# drawing only\n", encoding="utf-8")
    assert cache.fingerprint(copy) == before  # nothing of it is compiled
    dobac = copy / "control" / "dobac.py"
    dobac.write_text(dobac.read_text(encoding="utf-8") + "\n# a kernel edited\n")
    edited = cache.fingerprint(copy)
    assert edited != before  # the tick starts compiled around it change with it
    (copy / "control" / "layout.py").write_text("LAW_DT = 1\n", encoding="utf-8")
    assert cache.fingerprint(copy) not in (before, edited)  # a frozen constant too


def test_the_folder_is_under_numba_cache_dir_and_used_by_numba(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path), "PYTHONPATH": str(ROOT)}
    code = "import dobac_pin, numba; print(numba.config.CACHE_DIR)"
    shown = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    ).stdout.strip()
    assert Path(shown) == tmp_path / "dobac-pin" / f"numba-{cache.fingerprint()}"
    assert Path(shown).is_dir()
    assert numba.config.CACHE_DIR == str(cache.FOLDER)  # this process too


def test_the_home_cache_is_used_without_numba_cache_dir(tmp_path):
    root = cache.cache_root({"XDG_CACHE_HOME": str(tmp_path)})
    assert root == tmp_path / "dobac-pin"
    assert (
        cache.cache_root({"NUMBA_CACHE_DIR": str(tmp_path / "n")}) == tmp_path / "n" / "dobac-pin"
    )


def test_old_versions_are_pruned_the_current_kept(tmp_path):
    folders = [tmp_path / f"numba-{i:016x}" for i in range(6)]
    for age, folder in enumerate(folders):
        folder.mkdir()
        os.utime(folder, (1_000_000 + age, 1_000_000 + age))
    (tmp_path / "other").mkdir()  # not a version: left alone
    current = folders[0]  # the oldest, but in use
    cache.prune(tmp_path, current, keep=3)
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == sorted([current.name, folders[5].name, folders[4].name, "other"])
