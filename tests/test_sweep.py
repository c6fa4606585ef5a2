"""sweep(): records in input order, errors recorded, streamed atomically, resumable."""

import json
import os
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from functools import partial
from pathlib import Path

import pytest

from dobac_pin.studies.sweep import params_key, read_records, sweep

sys.path.insert(0, str(Path(__file__).parent))
import sweep_functions  # noqa: E402
from records import timeless  # noqa: E402


def test_records_come_in_input_order_with_errors_recorded():
    params = [{"x": x} for x in (3, -1, 2, 0, -5, 1)]
    records = sweep(sweep_functions.square, params, max_workers=2, progress=False)
    assert [r["params"] for r in records] == params
    assert [r["result"]["y"] for r in records if "result" in r] == [9, 4, 0, 1]
    errors = [r for r in records if "error" in r]
    assert len(errors) == 2 and "ValueError: negative x: -1" in errors[0]["error"]
    assert records[0]["result"]["arr"] == [0, 3]  # numpy made JSON


def test_any_executor_gives_the_same_records(tmp_path):
    params = [{"x": x} for x in range(8)]
    with ThreadPoolExecutor(3) as pool:
        threaded = sweep(sweep_functions.square, params, executor=pool, progress=False)
    serial = sweep(sweep_functions.square, params, max_workers=1, progress=False)
    assert threaded == serial


def test_the_file_is_whole_json_lines_and_a_rerun_runs_nothing(tmp_path):
    out = tmp_path / "results.jsonl"
    log = tmp_path / "log"
    log.mkdir()
    params = [{"i": i, "log": str(log), "sleep": 0.0} for i in range(6)]
    first = sweep(sweep_functions.slow_logged, params, out=out, max_workers=2, progress=False)
    lines = out.read_text().splitlines()
    assert len(lines) == 6 and all(json.loads(x)["key"] for x in lines)
    again = sweep(sweep_functions.slow_logged, params, out=out, max_workers=2, progress=False)
    assert again == first
    assert len(list(log.iterdir())) == 6  # nothing ran twice
    assert not list(tmp_path.glob(".results.jsonl.*"))  # no temporary file left


def test_a_sweep_killed_midway_resumes_without_duplicates_or_gaps(tmp_path):
    out = tmp_path / "results.jsonl"
    log = tmp_path / "log"
    log.mkdir()
    n = 16
    script = f"""
import sys
sys.path.insert(0, {str(Path(__file__).parent)!r})
import sweep_functions
from dobac_pin.studies.sweep import sweep
params = [{{"i": i, "log": {str(log)!r}, "sleep": 0.15}} for i in range({n})]
sweep(sweep_functions.slow_logged, params, out={str(out)!r}, max_workers=1, progress=False)
"""
    # Its own process group, so the kill takes the sweep and its worker processes at once
    # (as a crash of the machine would), leaving no orphan behind.
    proc = subprocess.Popen([sys.executable, "-c", script], start_new_session=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(read_records(out)) < 4:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # no clean-up at all
    proc.wait()
    partial = read_records(out)
    assert 4 <= len(partial) < n
    # The same sets (the sleep is part of their identity), rerun into the same file.
    params = [{"i": i, "log": str(log), "sleep": 0.15} for i in range(n)]
    records = sweep(sweep_functions.slow_logged, params, out=out, max_workers=2, progress=False)
    assert [r["result"]["i"] for r in records] == list(range(n))
    lines = out.read_text().splitlines()
    keys = [json.loads(x)["key"] for x in lines]
    assert len(keys) == n and len(set(keys)) == n  # none duplicated, none missing
    assert set(keys) == {params_key(p) for p in params}
    calls = sorted(int(p.name.split("-")[0]) for p in log.iterdir())
    ran_twice = {i for i in calls if calls.count(i) > 1}
    recorded_before = {rec["params"]["i"] for rec in partial.values()}
    # A recorded set never runs again; only sets in flight at the kill (run, not recorded)
    # may run a second time.
    assert not ran_twice & recorded_before
    assert set(calls) == set(range(n))


def test_out_that_is_a_folder_is_refused(tmp_path):
    from dobac_pin.exceptions import ConfigError

    with pytest.raises(ConfigError, match="not a file"):
        sweep(sweep_functions.square, [{"x": 1}], out=tmp_path, progress=False)


def test_a_30_run_sweep_on_a_dask_local_cluster_equals_the_serial_sweep(tmp_path):
    distributed = pytest.importorskip("distributed")
    from dobac_pin.studies.sweep import paper_point

    params = [
        {"controller": c, "payload": p, "disturbance": d, "duration": 0.3}
        for c in ("controller1", "controller2")
        for p in (0.0, 0.5, 1.0)
        for d in (0.5, 1.0, 1.5, 2.0, 3.0)
    ]
    assert len(params) == 30
    serial = sweep(paper_point, params, max_workers=1, progress=False)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        with distributed.Client(cluster) as client:
            on_dask = sweep(
                paper_point,
                params,
                executor=client.get_executor(),
                out=tmp_path / "dask.jsonl",
                progress=False,
            )

    def untimed(records):  # each run's wall time per tick is its own
        return [{**r, "result": timeless(r["result"])} for r in records]

    assert untimed(on_dask) == untimed(serial)
    assert all("result" in r for r in serial)
    assert len({r["result"]["Mz"][0] for r in serial}) == 30  # every point differs


def test_paper_point_rejects_unknown_keys():
    from dobac_pin.exceptions import ConfigError
    from dobac_pin.studies.sweep import paper_point

    with pytest.raises(ConfigError, match="unknown keys"):
        paper_point({"payloads": 1.0})


def test_batched_chunks_fall_back_to_single_runs_when_a_batch_fails():
    params = [{"x": x} for x in (1, 2, 3, 4, -1, 6)]
    records = sweep(
        sweep_functions.square,
        params,
        max_workers=2,
        progress=False,
        batch_fn=sweep_functions.square_batch,
        chunk_size=3,
    )
    assert [r["params"] for r in records] == params
    assert all(r["result"].get("batched") for r in records[:3])  # first chunk: one batch
    assert "error" in records[4] and records[3]["result"]["y"] == 16  # second: one by one
    assert "batched" not in records[3]["result"]


def test_sweep_points_batched_equals_single_points():
    """A grid point is a run specification and a point; workers get plain dataclasses
    (no command-line namespace), batched or one by one, with the same records."""
    import pickle

    from dobac_pin.studies import paper_simulation, run_point, run_points

    spec = paper_simulation().replace(duration=0.3, window=None)
    assert pickle.loads(pickle.dumps(spec)) == spec  # it travels to workers as it is
    points = [
        {"controller": "controller1", "payload": 0.0, "disturbance": 1.0},
        {"controller": "controller2", "payload": 0.5, "disturbance": 2.0},
        {"controller": "pd", "payload": 0.5, "disturbance": 1.0},
        {"controller": "controller1", "payload": 0.5, "disturbance": 3.0},
    ]
    batched = run_points(spec, None, points)
    for point, b in zip(points, batched, strict=True):
        one = run_point(spec, None, point)
        assert b["controller"] == one["controller"] == point["controller"]
        for key in ("Mz", "mu", "sigma", "tau_max"):
            assert b[key] == pytest.approx(one[key], rel=1e-9, abs=1e-12)


def test_a_diverged_point_is_recorded_as_an_error_with_its_facts(tmp_path):
    """Single and batched points record a divergence the same way: an error and its facts."""
    from dobac_pin.studies import paper_simulation, run_point, run_points

    spec = paper_simulation().replace(duration=0.3, window=None, max_velocity=1e-3)
    point = {"controller": "controller1", "payload": 0.0, "disturbance": 1.0}
    one = sweep(partial(run_point, spec, None), [point], max_workers=1, progress=False)[0]
    many = sweep(
        partial(run_point, spec, None),
        [point, {**point, "payload": 0.5}],
        max_workers=1,
        progress=False,
        chunk_size=2,
        batch_fn=partial(run_points, spec, None),
    )
    for rec in (one, many[0]):
        assert "result" not in rec and "diverged" in rec["error"]
        assert rec["divergence"]["quantity"] == "velocity"
    assert one["divergence"] == many[0]["divergence"]
