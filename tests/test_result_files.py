"""Damaged, foreign and inconsistent result files: one ResultFileError in Python, one line
and exit status 2 on the command line (``dobac-pin play FILE``), never a traceback; a
result that would not load back is refused when saved, and nothing is written."""

from __future__ import annotations

import io
import json
import pickle
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import pytest

import dobac_pin as dp
from dobac_pin.cli.app import main
from dobac_pin.exceptions import ConfigError, DobacError, ResultFileError
from dobac_pin.sim.result import ARRAYS, SimulationResult

N, NV = 20, 2
DT = 5e-3


def make_result(n: int = N, nv: int = NV, divergence: dict | None = None) -> SimulationResult:
    rng = np.random.default_rng(3)
    t = np.arange(n) * DT
    series = {name: rng.normal(size=(n, nv)) for name in ARRAYS if name != "t"}
    for name in ("value", "wa_norm", "wc_norm"):
        series[name] = rng.normal(size=n)
    series["saturated"] = rng.random(n) < 0.2
    return SimulationResult(
        t=t,
        **series,
        controller="controller1",
        robot="two_link_planar",
        dt=DT,
        joint_names=("joint1", "joint2")[:nv] if nv <= 2 else tuple(f"j{i}" for i in range(nv)),
        meta={
            "robot": "two_link_planar",
            "ticks": n,
            "control_dt": DT,
            "record_every": 1,
            "lock": [],
            "package_dirs": [],
        },
        divergence=divergence,
    )


def good_bytes() -> bytes:
    with tempfile.TemporaryDirectory() as folder:
        return make_result().save(Path(folder) / "good.npz").read_bytes()


def contents() -> tuple[dict, dict]:
    """The header and the arrays of a good file, to spoil."""
    with np.load(io.BytesIO(good_bytes()), allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    return json.loads(str(arrays.pop("header"))), arrays


def npz(header, arrays, dumps: bool = True) -> bytes:
    buffer = io.BytesIO()
    np.savez(buffer, **({"header": json.dumps(header) if dumps else header} | arrays))
    return buffer.getvalue()


def spoil_header(change):
    def build() -> bytes:
        header, arrays = contents()
        return npz(change(header), arrays)

    return build


def spoil_arrays(change):
    def build() -> bytes:
        header, arrays = contents()
        change(arrays)
        return npz(header, arrays)

    return build


def corrupted() -> bytes:
    """A compressed member's data with bytes flipped (the zip's layout intact)."""
    data = bytearray(good_bytes())
    with zipfile.ZipFile(io.BytesIO(bytes(data))) as z:
        info = z.getinfo("q.npy")
    start = info.header_offset + 30 + len(info.filename) + 40  # into the deflated data
    for i in range(start, start + 16):
        data[i] ^= 0xFF
    return bytes(data)


def npy() -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, np.zeros((N, NV)))
    return buffer.getvalue()


def pickled_npy() -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, np.array([{"x": 1}], dtype=object), allow_pickle=True)
    return buffer.getvalue()


def foreign_zip() -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as z:
        z.writestr("readme.txt", "not a result")
    return buffer.getvalue()


def object_header() -> bytes:
    _, arrays = contents()
    buffer = io.BytesIO()
    np.savez(buffer, header=np.array({"format": 2}, dtype=object), **arrays)
    return buffer.getvalue()


def object_array() -> bytes:
    header, arrays = contents()
    arrays["q"] = np.array([None] * N, dtype=object)
    buffer = io.BytesIO()
    np.savez(buffer, header=json.dumps(header), **arrays)
    return buffer.getvalue()


def setitem(key, value):
    def change(d):
        d[key] = value
        return d

    return change


def meta_item(key, value):
    def change(h):
        h["meta"][key] = value
        return h

    return change


def without(key):
    def change(d):
        del d[key]
        return d

    return change


def at(name, index, value):
    def change(arrays):
        arrays[name] = arrays[name].copy()
        arrays[name][index] = value

    return change


def reshaped(name, shape_of):
    def change(arrays):
        arrays[name] = np.zeros(shape_of(arrays[name]), dtype=arrays[name].dtype)

    return change


def _no_header() -> bytes:
    buffer = io.BytesIO()
    np.savez(buffer, x=np.zeros(3))
    return buffer.getvalue()


# (case, build the file's bytes, what the message says)
CASES = [
    ("empty", lambda: b"", "the file is empty (0 bytes)"),
    ("truncated", lambda: good_bytes()[: len(good_bytes()) // 2], "damaged"),
    ("corrupted", corrupted, "damaged"),
    ("text", lambda: b"hello, world\n" * 10, "neither an .npz archive nor an .npy array"),
    ("random bytes", lambda: np.random.default_rng(0).bytes(4096), "neither an .npz"),
    ("npy renamed npz", npy, "a single array (an .npy file)"),
    ("pickled npy", pickled_npy, "an object array (pickled), which dobac_pin never loads"),
    ("zip, not npz", foreign_zip, "no header (it holds: 'readme.txt')"),
    ("npz without header", lambda: _no_header(), "no header (it holds: 'x')"),
    ("pickled header", object_header, "'header' is an object array (pickled)"),
    ("pickled array", object_array, "'q' is an object array (pickled)"),
    (
        "header of numbers",
        lambda: npz(np.array(3.0), contents()[1], dumps=False),
        "header is not a JSON text",
    ),
    (
        "header not JSON",
        lambda: npz("{not json", contents()[1], dumps=False),
        "header is not valid JSON",
    ),
    ("header {}", spoil_header(lambda h: {}), "'format' is None, not a format number"),
    ("header a list", spoil_header(lambda h: [h]), "header is a JSON list, not an object"),
    ("header a string", spoil_header(lambda h: "x"), "header is a JSON str, not an object"),
    (
        "format newer",
        spoil_header(setitem("format", 99)),
        "format 99; this dobac_pin reads formats 1 to 3 (upgrade dobac-pin)",
    ),
    ("format a string", spoil_header(setitem("format", "2")), "'format' is '2'"),
    ("format a bool", spoil_header(setitem("format", True)), "'format' is True"),
    ("format 0", spoil_header(setitem("format", 0)), "format 0; this dobac_pin reads"),
    ("no robot", spoil_header(without("robot")), "its header has no 'robot'"),
    (
        "controller a number",
        spoil_header(setitem("controller", 3)),
        "its header's 'controller' is 3, not a string",
    ),
    ("dt a string", spoil_header(setitem("dt", "0.005")), "'dt' is '0.005', not a finite number"),
    ("dt NaN", spoil_header(setitem("dt", float("nan"))), "'dt' is nan, not a finite number > 0"),
    ("dt zero", spoil_header(setitem("dt", 0)), "'dt' is 0, not a finite number > 0"),
    ("dt negative", spoil_header(setitem("dt", -DT)), "not a finite number > 0"),
    ("dt of other samples", spoil_header(setitem("dt", 2 * DT)), "not spaced by its dt = 0.01"),
    (
        "joint_names a string",
        spoil_header(setitem("joint_names", "j1,j2")),
        "'joint_names' is 'j1,j2', not a list of strings",
    ),
    ("joint_names numbers", spoil_header(setitem("joint_names", [1, 2])), "not a list of strings"),
    (
        "joint_names too many",
        spoil_header(setitem("joint_names", ["a", "b", "c"])),
        "names 3 joints for nv = 2",
    ),
    ("meta a list", spoil_header(setitem("meta", [])), "'meta' is [], not a JSON object"),
    ("meta ticks a string", spoil_header(meta_item("ticks", "20")), "meta's 'ticks' is '20'"),
    ("meta ticks negative", spoil_header(meta_item("ticks", -1)), "not an integer >= 0"),
    ("meta control_dt null", spoil_header(meta_item("control_dt", None)), "'control_dt' is None"),
    (
        "meta saved_every 0",
        spoil_header(meta_item("saved_every", 0)),
        "'saved_every' is 0, not an integer >= 1",
    ),
    (
        "meta lock a string",
        spoil_header(meta_item("lock", "joint1")),
        "'lock' is 'joint1', not a list of strings",
    ),
    ("meta robot_source", spoil_header(meta_item("robot_source", ["ur5"])), "'robot_source'"),
    (
        "divergence a string",
        spoil_header(setitem("divergence", "yes")),
        "'divergence' is 'yes', not null or an object",
    ),
    (
        "divergence empty",
        spoil_header(setitem("divergence", {})),
        "divergence record has no 'time'",
    ),
    (
        "divergence time text",
        spoil_header(
            setitem("divergence", {"time": "1", "joint": "j", "quantity": "velocity", "value": 1.0})
        ),
        "divergence record's 'time' is '1', not a number",
    ),
    ("missing q", spoil_arrays(without("q")), "misses the arrays q"),
    (
        "missing several",
        spoil_arrays(lambda a: [a.pop(k) for k in ("tau", "wa_norm")]),
        "misses the arrays tau, wa_norm",
    ),
    ("q 1-D", spoil_arrays(reshaped("q", lambda a: (N,))), "'q' has shape (20,), not (n, nq)"),
    ("q no columns", spoil_arrays(reshaped("q", lambda a: (N, 0))), "'q' has shape (20, 0)"),
    (
        "v of other samples",
        spoil_arrays(reshaped("v", lambda a: (N + 1, NV))),
        "'v' has shape (21, 2), not (n, nv) with n = 20",
    ),
    (
        "tau of 3 joints",
        spoil_arrays(reshaped("tau", lambda a: (N, 3))),
        "'tau' has shape (20, 3), not (20, 2) (n, nv)",
    ),
    (
        "q_ref of nv columns",
        spoil_arrays(lambda a: a.update(q=np.zeros((N, 3)), q_ref=np.zeros((N, 2)))),
        "'q_ref' has shape (20, 2), not (20, 3) (n, nq)",
    ),
    (
        "nq below nv",
        spoil_arrays(reshaped("q", lambda a: (N, 1))),
        "q has 1 columns, fewer than the 2 of v",
    ),
    ("value 2-D", spoil_arrays(reshaped("value", lambda a: (N, 1))), "'value' has shape (20, 1)"),
    ("t 2-D", spoil_arrays(reshaped("t", lambda a: (N, 1))), "'t' has shape (20, 1), not (n,)"),
    (
        "t empty",
        spoil_arrays(lambda a: a.update({k: v[:0] for k, v in a.items()})),
        "'t' has shape (0,), not (n,) with n >= 1",
    ),
    (
        "q of integers",
        spoil_arrays(lambda a: a.update(q=a["q"].astype(int))),
        "'q' has dtype int64, not float",
    ),
    (
        "t complex",
        spoil_arrays(lambda a: a.update(t=a["t"].astype(complex))),
        "'t' has dtype complex128, not float",
    ),
    (
        "saturated float",
        spoil_arrays(lambda a: a.update(saturated=a["saturated"].astype(float))),
        "'saturated' has dtype float64, not bool",
    ),
    ("t NaN", spoil_arrays(at("t", 4, np.nan)), "times 't' are not all finite"),
    (
        "t out of order",
        spoil_arrays(lambda a: a.update(t=a["t"][::-1].copy())),
        "not spaced by its dt",
    ),
    ("q NaN", spoil_arrays(at("q", (5, 1), np.nan)), "'q' is not finite at t = 0.025 s (sample 5)"),
    ("q_ref inf", spoil_arrays(at("q_ref", (0, 0), np.inf)), "'q_ref' is not finite at t = 0 s"),
    ("value NaN", spoil_arrays(at("value", 7, np.nan)), "'value' is not finite"),
    (
        "last sample NaN, run not diverged",
        spoil_arrays(at("v", (N - 1, 0), np.nan)),
        "'v' is not finite at t = 0.095 s (sample 19)",
    ),
]


@pytest.fixture(params=CASES, ids=[c[0] for c in CASES])
def bad_file(request, tmp_path):
    name, build, reason = request.param
    path = tmp_path / "bad.npz"
    path.write_bytes(build())
    return path, reason


def test_a_bad_file_raises_one_specific_error(bad_file):
    path, reason = bad_file
    with pytest.raises(ResultFileError) as caught:
        SimulationResult.load(path)
    error = caught.value
    assert isinstance(error, DobacError) and dp.ResultFileError is ResultFileError
    assert error.path == str(path) and reason in error.reason
    assert str(error) == f"{str(path)!r} is not a dobac_pin result file: {error.reason}"
    assert error.__cause__ is None and error.__suppress_context__  # the reason says it all


def test_play_reports_a_bad_file_in_one_line(bad_file, capsys):
    path, reason = bad_file
    assert main(["play", str(path)]) == 2
    out, err = capsys.readouterr()
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith(f"dobac-pin: error: {str(path)!r} is not a dobac_pin result file: ")
    assert reason in err
    assert not path.with_suffix(".html").exists()


def test_the_error_keeps_its_facts_through_pickling(tmp_path):
    error = ResultFileError(tmp_path / "x.npz", "it is empty")
    back = pickle.loads(pickle.dumps(error))
    assert type(back) is ResultFileError and vars(back) == vars(error)
    assert str(back) == str(error)


@pytest.mark.parametrize(
    "make, reason",
    [
        (lambda p: p, "no result file at this path"),
        (lambda p: p.parent, "it is a folder"),
    ],
)
def test_no_file_there(tmp_path, make, reason):
    with pytest.raises(ResultFileError, match=reason):
        SimulationResult.load(make(tmp_path / "missing.npz"))


def test_an_unreadable_file_says_so(tmp_path):
    import os

    path = make_result().save(tmp_path / "locked.npz")
    path.chmod(0)
    try:
        if os.access(path, os.R_OK):
            pytest.skip("running as a user who reads any file (root)")
        with pytest.raises(ResultFileError, match="it cannot be read"):
            SimulationResult.load(path)
    finally:
        path.chmod(0o644)


def test_a_diverged_run_may_end_on_a_non_finite_sample(tmp_path):
    """The run stops at the tick its state went non-finite: that last sample is the fact."""
    record = {
        "time": 0.1,
        "joint": "joint1",
        "quantity": "velocity",
        "value": float("nan"),
        "message": "simulation diverged",
    }
    result = make_result(divergence=record)
    result.v[-1, 0] = np.nan
    result.lumped_true[-1] = np.inf
    loaded = SimulationResult.load(result.save(tmp_path / "diverged.npz"))
    assert loaded.diverged and np.isnan(loaded.divergence["value"])
    assert np.array_equal(loaded.v, result.v, equal_nan=True)
    result.q[-2, 0] = np.nan  # but not before it
    with pytest.raises(ConfigError, match="'q' is not finite at t = 0.09 s"):
        result.save(tmp_path / "worse.npz")


def test_unknown_meta_and_extra_arrays_are_kept_and_ignored(tmp_path):
    header, arrays = contents()
    header["meta"]["note"] = {"by": "a user", "n": [1, 2]}
    arrays["extra"] = np.arange(3)
    path = tmp_path / "extra.npz"
    path.write_bytes(npz(header, arrays))
    loaded = SimulationResult.load(path)
    assert loaded.meta["note"] == {"by": "a user", "n": [1, 2]}
    np.testing.assert_array_equal(loaded.q, arrays["q"])


@pytest.mark.parametrize(
    "spoil, reason",
    [
        (lambda r: setattr(r, "dt", 0.0), "'dt' is 0.0, not a finite number > 0"),
        (lambda r: r.q.__setitem__((3, 0), np.nan), "'q' is not finite at t = 0.015 s"),
        (lambda r: setattr(r, "joint_names", ("j1",)), "names 1 joints for nv = 2"),
        (lambda r: setattr(r, "tau", r.tau[:, :1]), "'tau' has shape (20, 1), not (20, 2)"),
        (lambda r: setattr(r, "saturated", r.saturated.astype(int)), "'saturated' has dtype int64"),
        (lambda r: r.meta.update(ticks="20"), "meta's 'ticks' is '20'"),
        (lambda r: r.meta.update(gains=np.ones(2)), "header cannot be written as JSON"),
        (lambda r: setattr(r, "t", r.t[:0]), "'t' has shape (0,)"),
    ],
)
def test_a_result_that_would_not_load_is_not_saved(tmp_path, spoil, reason):
    result = make_result()
    spoil(result)
    with pytest.raises(ConfigError, match="cannot be saved") as caught:
        result.save(tmp_path / "out" / "run.npz")
    assert reason in str(caught.value)
    assert not (tmp_path / "out").exists()  # refused before anything is written


@pytest.mark.parametrize("every", [0, -1, 1.5, True, "2"])
def test_save_every_must_be_a_positive_integer(tmp_path, every):
    with pytest.raises(ConfigError, match="every"):
        make_result().save(tmp_path / "run.npz", every=every)
    assert not (tmp_path / "run.npz").exists()


def test_read_of_the_header_alone(tmp_path):
    from dobac_pin.sim import result_file

    header, arrays = result_file.read(make_result().save(tmp_path / "run.npz"), arrays=False)
    assert header["joint_names"] == ["joint1", "joint2"] and arrays == {}


@pytest.mark.parametrize("case", ["truncated", "header a list", "joint_names numbers"])
def test_the_report_of_a_folder_with_a_bad_file_still_builds(tmp_path, case):
    """The report reads joint names from a run's file: a bad one leaves it to say joint 1."""
    from dobac_pin.viz.report import write_report

    build = {c[0]: c[1] for c in CASES}[case]
    (tmp_path / "pd.npz").write_bytes(build())
    run = {
        "controller": "pd",
        "file": "pd.npz",
        "Mz": [0.1, 0.2],
        "mu": [0.1, 0.1],
        "sigma": [0.0, 0.0],
    }
    (tmp_path / "metrics.json").write_text(json.dumps({"robot": "arm", "runs": {"pd": run}}))
    text = write_report(tmp_path).read_text()
    assert "<th>joint 1</th>" in text and "<th>joint 2</th>" in text
