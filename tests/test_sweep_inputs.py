"""What a user types to `dobac-pin sweep`, and what its files hold, never crashes it, never
exhausts the machine and never silently changes the run: one line and exit status 2,
before anything runs or is written."""

from __future__ import annotations

import itertools
import json
import os
import pickle
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from dobac_pin.cli import main
from dobac_pin.cli.common import executor_kind
from dobac_pin.exceptions import ConfigError, DobacError, SweepFileError
from dobac_pin.studies.sweep import MAX_SETS, max_workers_limit, params_key, read_records, sweep

sys.path.insert(0, str(Path(__file__).parent))
import sweep_functions  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
BASE = [
    "sweep",
    "--robot",
    "two_link_planar",
    "--controllers",
    "pd",
    "--duration",
    "0.1",
    "--quiet",
]
GRID = ["--grid", "payload=0,0.5"]


def one_line_error(argv, capsys, *fragments) -> str:
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 2, (out, err)
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("dobac-pin: "), err
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


# --- the command line ---------------------------------------------------------------------
@pytest.mark.parametrize("workers", ["0", "-3", "two", "1.5"])
def test_workers_below_one_or_not_a_number_is_refused(tmp_path, capsys, workers):
    one_line_error(
        [*BASE, *GRID, "--workers", workers, "--out", str(tmp_path / "s")],
        capsys,
        "--workers must be an integer >= 1",
    )
    assert not (tmp_path / "s").exists()


def test_workers_beyond_the_machine_are_refused_before_anything_starts(tmp_path, capsys):
    limit = max_workers_limit()
    line = one_line_error(
        [*BASE, *GRID, "--workers", "100000", "--out", str(tmp_path / "s")],
        capsys,
        "--workers = 100000",
        f"at most {limit}",
    )
    assert "per core" in line
    assert not (tmp_path / "s").exists()


def test_more_workers_than_runs_start_one_per_run_and_say_so(tmp_path, capsys):
    workers = min(4, max_workers_limit())
    argv = [
        "sweep",
        "--robot",
        "two_link_planar",
        "--controllers",
        "pd",
        "--duration",
        "0.1",
        *GRID,
        "--workers",
        str(workers),
        "--out",
        str(tmp_path / "s"),
    ]
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert f"note: 2 runs: 2 worker processes, not {workers}" in err


@pytest.mark.parametrize("executor", ["nonsense", "dask2", "tcp//host:1", "host:port", ""])
def test_an_unknown_executor_is_refused_listing_the_valid_ones(tmp_path, capsys, executor):
    one_line_error(
        [*BASE, *GRID, "--executor", executor, "--out", str(tmp_path / "s")],
        capsys,
        "--executor must be process or dask or a Dask scheduler's address",
    )
    assert not (tmp_path / "s").exists()


@pytest.mark.parametrize(
    "executor",
    [
        "process",
        "dask",
        "tcp://10.0.0.5:8786",
        "localhost:8786",
        "tls://scheduler.example.org:8786",
    ],
)
def test_the_valid_executors_are_accepted(executor):
    assert executor_kind(executor) == executor


@pytest.mark.parametrize(
    "grids, fragment",
    [
        (["payload="], "--grid payload= has no values"),
        (["payload=0,,1"], "an empty value"),
        (["payload=0,1,"], "an empty value"),
        (["payload=1,x"], "values must be numbers, got 'x'"),
        (["payload=nan"], "values must be finite and >= 0, got 'nan'"),
        (["disturbance=inf"], "values must be finite and >= 0"),
        (["payload=1e400"], "values must be finite and >= 0"),
        (["disturbance=-0.5"], "values must be finite and >= 0"),
        (["payload=0,0.0"], "--grid payload: 0.0 is given twice"),
        (["mass=1"], "NAME one of payload, disturbance"),
        (["payload=0", "payload=1"], "--grid = 'payload' is invalid: is given twice"),
        ([], "a sweep needs at least one --grid"),
    ],
)
def test_bad_grids_are_refused(tmp_path, capsys, grids, fragment):
    argv = [
        *BASE,
        *itertools.chain.from_iterable(("--grid", g) for g in grids),
        "--out",
        str(tmp_path / "s"),
    ]
    one_line_error(argv, capsys, fragment)
    assert not (tmp_path / "s").exists()


def test_a_huge_grid_is_refused_with_its_size_before_any_point_is_made(tmp_path, capsys):
    values = ",".join(str(i) for i in range(2000))
    line = one_line_error(
        [
            "sweep",
            "--robot",
            "two_link_planar",
            "--grid",
            f"payload={values}",
            "--grid",
            f"disturbance={values}",
            "--out",
            str(tmp_path / "s"),
        ],
        capsys,
        "4 controllers x 2000 payload x 2000 disturbance",
        "= 16,000,000 runs",
        f"at most {MAX_SETS:,}",
    )
    assert "split it" in line
    assert not (tmp_path / "s").exists()


# --- a read-only output folder (root writes anywhere: dropped capabilities, via setpriv) ---
def _unprivileged() -> list[str]:
    if os.geteuid() != 0:
        return []
    if shutil.which("setpriv") is None:
        pytest.skip("root, and no setpriv to drop the capability to write anywhere")
    return ["setpriv", "--bounding-set", "-dac_override,-dac_read_search", "--"]


def _cli(argv, cwd):
    return subprocess.run(
        [*_unprivileged(), sys.executable, "-m", "dobac_pin.cli", *argv],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )


def test_a_read_only_output_folder_is_refused_before_any_run(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        for out in (locked / "new", locked):  # a folder to make there; the folder itself
            done = _cli([*BASE, *GRID, "--out", str(out)], tmp_path)
            assert done.returncode == 2, done.stderr
            assert "Traceback" not in done.stderr and len(done.stderr.splitlines()) == 1
            assert "is not writable" in done.stderr, done.stderr
        assert list(locked.iterdir()) == []
    finally:
        locked.chmod(0o755)


# --- damaged sweep files -----------------------------------------------------------------
@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    """A finished two-run sweep folder (copied by each test that damages it)."""
    out = tmp_path_factory.mktemp("finished") / "s"
    assert main([*BASE, *GRID, "--workers", "1", "--out", str(out)]) == 0
    return out


@pytest.fixture
def copy(finished, tmp_path) -> Path:
    out = tmp_path / "s"
    shutil.copytree(finished, out)
    return out


def _lines(path: Path) -> list[str]:
    return path.read_text().splitlines()


@pytest.mark.parametrize(
    "text, problem",
    [
        ('{"robot": "two_link_planar", "opt', "not JSON"),
        ("[1, 2]", "a sweep.json holds ['robot', 'options', 'grid', 'spec', 'files'], got list"),
        ('{"robot": "two_link_planar"}', "got ['robot']"),
        ("", "not JSON"),
    ],
)
def test_a_damaged_sweep_json_is_refused(copy, capsys, text, problem):
    (copy / "sweep.json").write_text(text)
    before = (copy / "results.jsonl").read_text()
    one_line_error(
        [*BASE, *GRID, "--out", str(copy)],
        capsys,
        f"{str(copy / 'sweep.json')!r} is not a dobac_pin sweep file: ",
        problem,
    )
    assert (copy / "results.jsonl").read_text() == before
    assert main([*BASE, *GRID, "--out", str(copy), "--force"]) == 0  # --force starts over
    capsys.readouterr()


def _damage(kind: str, lines: list[str]) -> str:
    first, second = (json.loads(x) for x in lines)
    if kind == "not JSON":
        return "\n".join(["{not json", lines[1]]) + "\n"
    if kind == "cut short inside":
        return "\n".join([lines[0][:20], lines[1]]) + "\n"
    if kind == "a list":
        return "\n".join(["[1, 2, 3]", lines[1]]) + "\n"
    if kind == "no key":
        return "\n".join([json.dumps({"params": first["params"], "result": {}}), lines[1]]) + "\n"
    if kind == "both":
        return json.dumps({**first, "error": "x"}) + "\n" + lines[1] + "\n"
    if kind == "edited params":
        first["params"]["payload"] = 7.0
        return json.dumps(first) + "\n" + lines[1] + "\n"
    if kind == "twice":
        return "\n".join([lines[0], lines[1], lines[0]]) + "\n"
    if kind == "another sweep":
        return json.dumps({**first, "sweep": "0123456789abcdef"}) + "\n" + lines[1] + "\n"
    if kind == "unknown field":
        return json.dumps({**first, "note": 1}) + "\n" + lines[1] + "\n"
    raise AssertionError(kind)


@pytest.mark.parametrize(
    "kind, problem",
    [
        ("not JSON", "line 1 is not JSON"),
        ("cut short inside", "line 1 is not JSON"),
        ("a list", "line 1: a JSON list, not a record"),
        ("no key", "line 1: a record needs a string 'key'"),
        ("both", "line 1: a record has exactly one of 'result' and 'error'"),
        ("edited params", "is not that of its params"),
        ("twice", "line 3 repeats the set"),
        ("another sweep", "line 1: a record of another sweep (0123456789abcdef"),
        ("unknown field", "line 1: unknown fields ['note']"),
    ],
)
def test_a_damaged_results_file_is_refused_and_left_as_it_is(copy, capsys, kind, problem):
    results = copy / "results.jsonl"
    results.write_text(_damage(kind, _lines(results)))
    before = results.read_text()
    one_line_error(
        [*BASE, *GRID, "--out", str(copy)],
        capsys,
        f"{str(results)!r} is not a dobac_pin sweep file: ",
        problem,
    )
    assert results.read_text() == before


def test_a_results_file_not_utf8_is_refused(copy, capsys):
    (copy / "results.jsonl").write_bytes(b'{"key": "\xff\xfe"}\n')
    one_line_error([*BASE, *GRID, "--out", str(copy)], capsys, "not UTF-8 text")


def test_a_last_line_cut_short_by_a_kill_is_dropped_said_and_run_again(copy, capsys):
    results = copy / "results.jsonl"
    whole = _lines(results)
    results.write_text(whole[0] + "\n" + whole[1][: len(whole[1]) // 2])  # no newline
    code = main([*BASE, *GRID, "--out", str(copy)])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert f"dobac-pin: warning: {results}: dropped its last line, cut short" in err
    again = [json.loads(x) for x in _lines(results)]
    assert sorted(r["params"]["payload"] for r in again) == [0.0, 0.5]
    assert all("result" in r for r in again)


def test_records_carry_their_sweep_and_a_resume_reads_them(copy, capsys):
    records = [json.loads(x) for x in _lines(copy / "results.jsonl")]
    assert len({r["sweep"] for r in records}) == 1
    before = (copy / "results.jsonl").read_text()
    assert main([*BASE, *GRID, "--out", str(copy)]) == 0
    assert (copy / "results.jsonl").read_text() == before  # nothing ran again
    capsys.readouterr()


# --- the library --------------------------------------------------------------------------
@pytest.mark.parametrize("workers", [0, -1, 2.0, "2", max_workers_limit() + 1])
def test_sweep_refuses_max_workers_out_of_range(workers):
    with pytest.raises(ConfigError, match="max_workers"):
        sweep(sweep_functions.square, [{"x": 1}], max_workers=workers, progress=False)


def test_sweep_refuses_more_sets_than_its_limit_without_reading_them_all():
    endless = ({"x": i} for i in itertools.count())  # would exhaust memory if read whole
    with pytest.raises(ConfigError, match=f"at most {MAX_SETS:,}"):
        sweep(sweep_functions.square, endless, progress=False)
    assert next(endless)["x"] == MAX_SETS + 1  # MAX_SETS + 1 were read, no more


def test_read_records_errors_are_specific_and_survive_pickling(tmp_path):
    path = tmp_path / "r.jsonl"
    path.write_text("3\n")
    with pytest.raises(SweepFileError, match="a JSON int, not a record") as info:
        read_records(path)
    assert isinstance(info.value, DobacError)
    again = pickle.loads(pickle.dumps(info.value))
    assert (again.path, again.problem, str(again)) == (
        str(path),
        info.value.problem,
        str(info.value),
    )


def test_read_records_takes_blank_lines_and_a_last_line_without_newline(tmp_path):
    path = tmp_path / "r.jsonl"
    rec = {"key": params_key({"x": 1}), "params": {"x": 1}, "result": 1}
    path.write_text(
        "\n"
        + json.dumps(rec)
        + "\n\n"
        + json.dumps(rec | {"key": params_key({"x": 2}), "params": {"x": 2}})
    )
    assert sorted(r["params"]["x"] for r in read_records(path).values()) == [1, 2]
