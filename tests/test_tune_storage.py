"""Studies shared between processes: two `dobac-pin tune` processes on one journal file,
on one SQLite database, and on a real PostgreSQL server (Debian's, which .ci/run
installs; the fixture starts a throwaway one on a unix socket and stops it)."""

from __future__ import annotations

import glob
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import optuna
import pytest
from optuna.trial import TrialState

from dobac_pin.studies.tuning.storage import JOURNAL, study_name
from dobac_pin.studies.tuning.study import WORKER

ROOT = Path(__file__).resolve().parents[1]
# Enough trials (of 0.2 s or so each) that the second process is up before the first is
# done with them all, however long either takes to start on a busy machine.
TRIALS = 40


def tune_process(out: Path, storage: str | None = None) -> subprocess.Popen:
    argv = [sys.executable, "-m", "dobac_pin.cli", "tune", "--robot", "two_link_planar"]
    argv += ["--controllers", "dob", "--trials", str(TRIALS), "--duration", "1", "--workers", "1"]
    argv += ["--heldout", "1", "--out", str(out), "--quiet", "--no-show"]
    if storage is not None:
        argv += ["--storage", storage]
    return subprocess.Popen(
        argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def two_workers_on_one_study(tmp_path: Path, storage: str | None, url: str) -> None:
    """Two processes tune the same study: together they run TRIALS trials (each asks until
    the study holds them: at most one more, asked by both at once), both take part, and
    every trial finished."""
    runs = [tune_process(tmp_path / f"out{i}" if storage else tmp_path, storage) for i in (0, 1)]
    for p in runs:
        out, err = p.communicate(timeout=600)
        assert p.returncode == 0, err
    study = optuna.load_study(study_name="dobac-pin tune: two_link_planar: dob", storage=url)
    trials = study.get_trials()
    assert TRIALS <= len(trials) <= TRIALS + 1
    assert all(t.state == TrialState.COMPLETE for t in trials)
    assert len({t.user_attrs[WORKER] for t in trials}) == 2


def test_two_processes_share_one_study_in_a_journal_file(tmp_path):
    url = optuna.storages.JournalStorage(
        optuna.storages.journal.JournalFileBackend(str(tmp_path / JOURNAL))
    )
    two_workers_on_one_study(tmp_path, None, url)


def test_two_processes_share_one_study_in_sqlite(tmp_path):
    url = f"sqlite:///{tmp_path / 'tune.db'}"
    two_workers_on_one_study(tmp_path, url, url)


@pytest.fixture
def postgres():
    """A throwaway PostgreSQL server, as the postgres user, on a unix socket in a temporary
    folder: its SQLAlchemy URL (database ``tune``)."""
    found = sorted(glob.glob("/usr/lib/postgresql/*/bin/initdb"))
    assert found, "Debian's postgresql is not installed (.ci/run installs it)"
    bin_dir = Path(found[-1]).parent
    root = Path(tempfile.mkdtemp(prefix="dobac-pg-"))
    os.chmod(root, 0o777)  # the postgres user writes its data and socket here
    data, socket = root / "data", root / "socket"
    socket.mkdir()
    os.chmod(socket, 0o777)

    def as_postgres(*cmd):
        subprocess.run(
            ["runuser", "-u", "postgres", "--", *map(str, cmd)],
            check=True,
            capture_output=True,
            cwd=root,
        )

    as_postgres(bin_dir / "initdb", "-D", data, "-A", "trust", "-U", "postgres")
    options = f"-k {socket} -c listen_addresses=''"
    as_postgres(bin_dir / "pg_ctl", "-D", data, "-o", options, "-l", root / "log", "-w", "start")
    try:
        as_postgres(bin_dir / "createdb", "-h", socket, "-U", "postgres", "tune")
        yield f"postgresql+psycopg2://postgres@/tune?host={socket}"
    finally:
        as_postgres(bin_dir / "pg_ctl", "-D", data, "-m", "immediate", "-w", "stop")
        shutil.rmtree(root, ignore_errors=True)


def test_two_processes_share_one_study_on_postgresql(tmp_path, postgres):
    two_workers_on_one_study(tmp_path, postgres, postgres)
    # a third run with the same settings continues the study: nothing more to do
    p = tune_process(tmp_path / "again", postgres)
    _, err = p.communicate(timeout=600)
    assert p.returncode == 0, err
    study = optuna.load_study(study_name=study_name("two_link_planar", "dob"), storage=postgres)
    assert len(study.get_trials()) <= TRIALS + 1
