"""numba's cache folder: one per version of the compiled code, so that a kernel changed
in one file never leaves another file's compiled caller stale (numba itself checks only
the file a function is written in)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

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


def test_the_package_caches_in_its_folder_a_users_function_where_it_would(tmp_path):
    """Under NUMBA_CACHE_DIR: the package's kernels in dobac-pin/numba-<fingerprint>, a
    compiled function of the user's own, defined after the import, where numba puts it."""
    user_dir = tmp_path / "user"
    user_dir.mkdir()
    (user_dir / "mymod.py").write_text(
        "import numba\n\n@numba.njit(cache=True)\ndef f(x):\n    return x + 1\n"
    )
    env = {
        **os.environ,
        "NUMBA_CACHE_DIR": str(tmp_path),
        "PYTHONPATH": os.pathsep.join((str(ROOT), str(user_dir))),
    }
    code = (
        "import dobac_pin, numba\n"
        "from dobac_pin.control import pd\n"
        "from dobac_pin.sim import _kernels\n"
        "print(pd.step._cache._cache_path)\n"
        "print(_kernels.TICK_STARTS[0]._cache._cache_path)\n"
        "print(numba.config.CACHE_DIR)\n"
        "import mymod\n"
        "print(mymod.f._cache._cache_path)\n"
    )
    kernel, tick, setting, user = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    ).stdout.split()
    folder = tmp_path / "dobac-pin" / f"numba-{cache.fingerprint()}"
    assert folder.is_dir()
    assert Path(kernel).parent == folder and Path(tick).parent == folder
    assert setting == str(tmp_path)  # given back
    assert folder not in Path(user).parents and tmp_path in Path(user).parents


def test_an_editors_lock_or_a_dangling_link_is_not_a_module(tmp_path):
    copy = tree(tmp_path)
    before = cache.fingerprint(copy)
    (copy / "control" / ".#dobac.py").symlink_to("root@host.1234:1700000000")  # Emacs
    (copy / "control" / ".dobac.py.swp.py").write_text("x")
    assert cache.fingerprint(copy) == before


def test_the_home_cache_is_used_without_numba_cache_dir(tmp_path):
    root = cache.cache_root({"XDG_CACHE_HOME": str(tmp_path)})
    assert root == tmp_path / "dobac-pin"
    assert (
        cache.cache_root({"NUMBA_CACHE_DIR": str(tmp_path / "n")}) == tmp_path / "n" / "dobac-pin"
    )


def test_old_versions_are_pruned_the_current_and_recent_kept(tmp_path):
    now = time.time()
    folders = [tmp_path / f"numba-{i:016x}" for i in range(6)]
    for age, folder in enumerate(folders):
        folder.mkdir()
        stamp = now - 30 * 86400 + age  # a month unused
        os.utime(folder, (stamp, stamp))
    os.utime(folders[1])  # used today
    (tmp_path / "other").mkdir()  # not a version: left alone
    current = folders[0]  # the oldest, but in use
    cache.prune(tmp_path, current, keep=3, stale_days=7)
    left = sorted(p.name for p in tmp_path.iterdir())
    # kept: the current, the two most recently used (today's, the newest old one), others
    assert left == sorted([current.name, folders[1].name, folders[5].name, "other"])
    cache.prune(tmp_path, current, keep=1, stale_days=7)
    assert folders[1].is_dir()  # used within the week: never removed
