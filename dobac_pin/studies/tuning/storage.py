"""Where a tuning's studies persist, so that a second run continues them.

By default in the output folder, ``DIR/study.journal``: Optuna's journal storage on a
file (an append-only log of JSON lines, under a file lock: several processes on one
machine share it). ``url`` takes any Optuna RDB URL instead (``sqlite:///tune.db``,
``postgresql://user@host/db``), so that processes on several machines share one study.

A study is named for the arm and the controller (:func:`study_name`) and remembers the
settings it was started under (:func:`open_study`): resuming it under other settings
(another budget, duration, sensor, search space...) is refused, naming what differs, and
a damaged journal or database is refused before anything is written to it.
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping
from pathlib import Path

import optuna
from optuna.storages.journal import JournalFileBackend, JournalStorage
from sqlalchemy.engine import make_url

from ...exceptions import ConfigError

JOURNAL = "study.journal"  # the default storage, in the output folder
SETTINGS = "dobac_pin.settings"
# Two processes that open a new database at once both create its tables, and one of them
# fails (PostgreSQL: a duplicate key); it tries again once the other is done.
SCHEMA_ATTEMPTS = 3
SCHEMA_WAIT = 1.0  # [s]  # the study's user attribute holding its settings


def check_journal(path: Path) -> None:
    """Refuse a journal file that is not Optuna's: a complete line that is not a JSON
    object with an ``op_code`` (a last line without its newline is another process's
    write in flight, and Optuna's own reader tolerates it)."""
    if not path.exists():
        return
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ConfigError("--out", str(path), f"cannot be read ({exc.strerror})") from None
    lines = data.split(b"\n")[:-1]  # the complete lines
    for number, line in enumerate(lines, start=1):
        try:
            entry = json.loads(line)
        except ValueError:
            entry = None
        if not (isinstance(entry, dict) and "op_code" in entry):
            raise ConfigError(
                "--out",
                str(path),
                f"is a damaged study journal (line {number} is not an Optuna log entry): "
                "it is left as it is; give another --out, or move it away to start over",
            )


def open_storage(out: Path, url: str | None = None):
    """The storage of a tuning writing to ``out``: the journal file ``out/study.journal``,
    or the RDB at ``url``. ConfigError for a damaged one or a database that cannot be
    reached (nothing is written to either)."""
    if url is None:
        path = Path(out) / JOURNAL
        check_journal(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        return JournalStorage(JournalFileBackend(str(path)))
    for attempt in range(SCHEMA_ATTEMPTS):
        try:
            return optuna.storages.RDBStorage(url)
        except ImportError as exc:  # the URL's driver is missing (psycopg2 for postgresql://)
            raise ConfigError("--storage", url, f"needs a database driver: {exc}") from None
        except Exception as exc:  # SQLAlchemy's errors: a damaged file, a server not there
            if attempt + 1 < SCHEMA_ATTEMPTS:  # or another process creating the tables
                time.sleep(SCHEMA_WAIT)
                continue
            reason = str(exc).splitlines()[0]
            raise ConfigError(
                "--storage", url, f"is not a usable study database ({reason})"
            ) from None
    raise AssertionError("unreachable")


def describe(url: str | None, out: Path) -> str:
    """Where the studies are, for the records: the journal's path or the URL without its
    password."""
    if url is None:
        return str(Path(out) / JOURNAL)
    try:
        return make_url(url).render_as_string(hide_password=True)
    except Exception:  # an URL SQLAlchemy does not parse: shown as it is given
        return url


def study_name(arm: str, controller: str) -> str:
    """The name of the study that tunes ``controller`` on the arm named ``arm``."""
    return f"dobac-pin tune: {arm}: {controller}"


def _normal(settings: Mapping) -> dict:
    """``settings`` as JSON gives it back (tuples as lists), for comparing."""
    return json.loads(json.dumps(dict(settings), sort_keys=True))


def open_study(storage, name: str, settings: Mapping, sampler, where: str) -> optuna.Study:
    """The study ``name`` in ``storage``, created with ``settings`` if it is new, or
    loaded if its settings are these (ConfigError naming what differs, else)."""
    settings = _normal(settings)
    try:
        existing = {s.study_name: s for s in optuna.get_all_study_summaries(storage)}
    except Exception as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ConfigError(
            "--storage", where, f"cannot be read as a study store ({reason})"
        ) from None
    if name in existing:
        stored = existing[name].user_attrs.get(SETTINGS)
        if stored is not None and stored != settings:
            differ = sorted(
                k for k in set(stored) | set(settings) if stored.get(k) != settings.get(k)
            )
            shown = "; ".join(
                f"{k}: {stored.get(k)!r} there, {settings.get(k)!r} here" for k in differ[:3]
            )
            raise ConfigError(
                "--out" if where.endswith(JOURNAL) else "--storage",
                where,
                f"holds the study {name!r} under other settings ({shown}): it is left as "
                "it is; give the same settings to continue it, or another --out or --storage",
            )
    study = optuna.create_study(
        storage=storage,
        study_name=name,
        sampler=sampler,
        direction="minimize",
        load_if_exists=True,
    )
    if SETTINGS not in study.user_attrs:  # new (or created by a process that just started)
        study.set_user_attr(SETTINGS, settings)
    return study
