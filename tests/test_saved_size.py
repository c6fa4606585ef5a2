"""The size of the runs' files: compressed, every 10th tick (5 ms) of the paper's 0.5 ms by
default, full resolution on request; the metrics always come from every tick."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest

import dobac_pin as dp
from dobac_pin.cli.app import main
from dobac_pin.sim.result import ARRAYS, SAVE_INTERVAL, SimulationResult, default_save_every

DURATION = 2.0  # [s] of the paper's 2-DOF study: 4000 ticks of 0.5 ms


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """Controller 1 and pd for 2 s, saved by default and at full resolution."""
    study = dp.paper_simulation().with_duration(DURATION).replace(controllers=("dobac", "pd"))
    arm = study.load_arm()
    small, full = tmp_path_factory.mktemp("default"), tmp_path_factory.mktemp("full")
    default = dp.run(study, arm=arm, out_dir=small)
    every_tick = dp.run(study, arm=arm, out_dir=full, save_every=1)
    return default, small, every_tick, full


def test_default_files_keep_every_10th_tick_bit_for_bit(saved):
    outcome, folder, *_ = saved
    for name, result in outcome.results.items():
        assert result.n == 4000 and result.saved_every == 1  # the run in memory: every tick
        loaded = SimulationResult.load(folder / outcome.records[name]["file"])
        assert loaded.n == 400 and loaded.saved_every == 10
        assert loaded.dt == result.dt * 10 and loaded.meta["control_dt"] == 5e-4
        assert loaded.duration == result.duration == pytest.approx(DURATION)
        for array in ARRAYS:
            np.testing.assert_array_equal(getattr(loaded, array), getattr(result, array)[::10])
        assert {k: v for k, v in loaded.meta.items() if k != "saved_every"} == result.meta


def test_metrics_come_from_every_tick_and_a_file_approximates_them(saved):
    outcome, folder, *_ = saved
    for name, result in outcome.results.items():
        record = outcome.records[name]
        full = dp.tracking_indices(result, DURATION / 2)
        assert record["Mz"] == [float(x) for x in full["Mz"]]  # bit for bit
        approx = dp.tracking_indices(SimulationResult.load(folder / record["file"]), DURATION / 2)
        assert np.all(approx["Mz"] <= full["Mz"])  # a maximum over fewer samples
        np.testing.assert_allclose(approx["Mz"], full["Mz"], rtol=0.05)
        np.testing.assert_allclose(approx["mu"], full["mu"], rtol=0.05)


def test_default_files_are_small_and_compressed(saved):
    outcome, folder, _, full = saved
    for record in outcome.records.values():
        small, big = folder / record["file"], full / record["file"]
        assert small.stat().st_size < 100_000  # bytes, for 2 s of a 2-DOF arm (full: 0.8 MB)
        assert small.stat().st_size * 8 < big.stat().st_size
        with zipfile.ZipFile(small) as z:
            assert all(i.compress_type == zipfile.ZIP_DEFLATED for i in z.infolist())
            assert sum(i.compress_size for i in z.infolist()) < sum(
                i.file_size for i in z.infolist()
            )


def test_full_resolution_round_trips_losslessly(saved):
    *_, outcome, folder = saved
    for name, result in outcome.results.items():
        loaded = SimulationResult.load(folder / outcome.records[name]["file"])
        for array in ARRAYS:
            a, b = getattr(loaded, array), getattr(result, array)
            assert a.dtype == b.dtype and np.array_equal(a, b), array
        assert loaded.meta == result.meta and loaded.dt == result.dt
        assert loaded.saved_every == 1 and "saved_every" not in loaded.meta


def test_decimated():
    result = make(101)
    half = result.decimated(2)
    assert half.n == 51 and half.dt == 2 * result.dt and half.saved_every == 2
    np.testing.assert_array_equal(half.q, result.q[::2])
    sixth = half.decimated(3)
    assert sixth.saved_every == 6 and sixth.dt == pytest.approx(6 * result.dt)
    np.testing.assert_array_equal(sixth.t, result.t[::6])
    assert result.saved_every == 1 and "saved_every" not in result.meta  # untouched
    assert result.decimated(1) is result
    assert sixth.duration == result.duration  # the run's ticks, not the samples'
    with pytest.raises(dp.ConfigError, match="every"):
        result.decimated(0)


def test_save_every_none_is_the_default_interval(tmp_path):
    result = make(200)
    loaded = SimulationResult.load(result.save(tmp_path / "run.npz", every=None))
    assert loaded.saved_every == default_save_every(result.dt) == 10
    np.testing.assert_array_equal(loaded.v, result.v[::10])


@pytest.mark.parametrize(
    "dt, every",
    [(5e-4, 10), (1e-3, 5), (2e-3, 2), (3e-3, 1), (1e-2, 1), (1e-4, 50), (SAVE_INTERVAL, 1)],
)
def test_default_save_every(dt, every):
    assert default_save_every(dt) == every
    assert every == 1 or every * dt <= SAVE_INTERVAL + 1e-12


def make(n: int) -> SimulationResult:
    rng = np.random.default_rng(5)
    t = np.arange(n) * 5e-4
    series = {k: rng.normal(size=(n, 2)) for k in ARRAYS if k != "t"}
    series.update(
        value=rng.normal(size=n),
        wa_norm=rng.random(n),
        wc_norm=rng.random(n),
        saturated=rng.random(n) < 0.5,
    )
    return SimulationResult(
        t=t,
        **series,
        controller="pd",
        robot="two_link_planar",
        dt=5e-4,
        joint_names=("joint1", "joint2"),
        meta={"ticks": n, "control_dt": 5e-4, "record_every": 1},
    )


@pytest.mark.parametrize("every, n", [("1", 400), ("3", 134), (None, 40)])
def test_simulate_record_every(tmp_path, capsys, every, n):
    """0.2 s at 0.5 ms is 400 ticks: every tick, every third, or the default tenth."""
    argv = [
        "simulate",
        "--robot",
        "two_link_planar",
        "--controllers",
        "pd",
        "--duration",
        "0.2",
        "--quiet",
        "--out",
        str(tmp_path / "out"),
    ]
    assert main(argv + (["--record-every", every] if every else [])) == 0, capsys.readouterr().err
    loaded = SimulationResult.load(tmp_path / "out" / "pd.npz")
    assert loaded.n == n and loaded.saved_every == (int(every) if every else 10)
    assert main(["play", str(tmp_path / "out" / "pd.npz")]) == 0
    assert (tmp_path / "out" / "pd.html").stat().st_size > 0


@pytest.mark.parametrize("value", ["0", "-2", "1.5", "x"])
def test_simulate_refuses_a_bad_record_every(tmp_path, capsys, value):
    argv = [
        "simulate",
        "--robot",
        "two_link_planar",
        "--controllers",
        "pd",
        "--duration",
        "0.2",
        "--quiet",
        "--out",
        str(tmp_path / "out"),
        "--record-every",
        value,
    ]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--record-every must be an integer >= 1" in err
    assert not (tmp_path / "out").exists()
