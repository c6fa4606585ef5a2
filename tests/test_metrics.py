"""dobac_pin.metrics and dobac_pin.result: indices on hand-made runs, lossless save/load."""

from __future__ import annotations

import math

import numpy as np
import pytest

import dobac_pin as dp
from dobac_pin import ConfigError, DobacError, SimulationResult, summary, tracking_indices
from dobac_pin.sim.metrics import estimate_rel_rms, saturated_fraction, torque_max, window_mask
from dobac_pin.sim.result import ARRAYS

DT = 1e-3  # [s]


def make_result(n: int, nv: int = 2, rng=None, **arrays) -> SimulationResult:
    """A result of n ticks with every array zero (or random) unless given."""
    rng = rng or np.random.default_rng(0)
    shapes = {
        "t": (n,),
        "value": (n,),
        "wa_norm": (n,),
        "wc_norm": (n,),
        "saturated": (n,),
        "q": (n, nv),
        "q_ref": (n, nv),
    }
    kw = {}
    for name in ARRAYS:
        shape = shapes.get(name, (n, nv))
        kw[name] = rng.normal(size=shape)
    kw["t"] = np.arange(n) * DT
    kw["saturated"] = rng.uniform(size=n) < 0.3
    kw.update(arrays)
    return SimulationResult(
        **kw,
        controller="controller1",
        robot="two_link_planar",
        dt=DT,
        joint_names=("joint1", "joint2")[:nv],
        meta={"duration": n * DT, "nested": {"list": [1, 2.5, "x"], "flag": True}},
    )


@pytest.fixture
def sine_run():
    """4 s run; the last 2 s hold e = A sin(2 pi f t) (4 full periods), before them junk."""
    n = 4000
    t = np.arange(n) * DT
    A = np.array([0.002, 0.01])  # [rad]
    e = A * np.sin(2 * np.pi * 2.0 * t)[:, None]
    e[t < 2.0] = 5.0  # must be outside the window
    return make_result(n, z1=e), A


def test_window_mask_takes_the_last_seconds(sine_run):
    result, _ = sine_run
    assert result.duration == pytest.approx(4.0)
    mask = window_mask(result, 2.0)
    assert mask.sum() == 2000
    assert result.t[mask][0] == pytest.approx(2.0)
    assert window_mask(result, result.duration).all()


def test_tracking_indices_of_a_sine(sine_run):
    result, A = sine_run
    idx = tracking_indices(result, 2.0)
    np.testing.assert_allclose(idx["Mz"], A, rtol=1e-12)
    np.testing.assert_allclose(idx["mu"], 2 * A / math.pi, rtol=1e-4)
    np.testing.assert_allclose(idx["sigma"], A * math.sqrt(0.5 - 4 / math.pi**2), rtol=1e-4)


def test_tracking_indices_see_the_junk_when_the_window_covers_it(sine_run):
    result, _ = sine_run
    np.testing.assert_array_equal(tracking_indices(result, 3.0)["Mz"], [5.0, 5.0])


@pytest.mark.parametrize("window", [4.5, 100.0, 0.0, -1.0, np.nan, np.inf])
def test_invalid_window_raises(sine_run, window):
    result, _ = sine_run
    with pytest.raises(ConfigError, match="window"):
        tracking_indices(result, window)


def test_estimate_rel_rms():
    n = 2000
    t = np.arange(n) * DT
    truth = np.stack((3.0 * np.sin(2 * np.pi * t), 0.5 * np.sin(2 * np.pi * t)), axis=1)
    exact = make_result(n, lumped_true=truth, lumped_hat=truth)
    np.testing.assert_array_equal(estimate_rel_rms(exact, 1.0), 0.0)
    scaled = make_result(n, lumped_true=truth, lumped_hat=1.1 * truth)
    np.testing.assert_allclose(estimate_rel_rms(scaled, 1.0), [0.1, 0.1], rtol=1e-12)
    offset = make_result(n, lumped_true=truth, lumped_hat=truth + np.array([0.3, 0.05]))
    # RMS of a sine of amplitude A over full periods is A / sqrt(2)
    expected = np.array([0.3 / (3.0 / math.sqrt(2)), 0.05 / (0.5 / math.sqrt(2))])
    np.testing.assert_allclose(estimate_rel_rms(offset, 1.0), expected, rtol=1e-9)


def test_torque_max_and_saturated_fraction():
    tau = np.array([[1.0, -7.0], [-3.0, 2.0], [0.5, 0.0], [2.0, 1.0]])
    sat = np.array([True, False, False, True])
    result = make_result(4, tau=tau, saturated=sat)
    np.testing.assert_array_equal(torque_max(result), [3.0, 7.0])
    assert saturated_fraction(result) == 0.5


def test_summary_record(sine_run):
    result, A = sine_run
    rec = summary(result, 2.0)
    assert rec["controller"] == "controller1"
    np.testing.assert_allclose(rec["Mz"], A)
    assert set(rec) >= {"Mz", "mu", "sigma", "tau_max", "estimate_rel_rms", "saturated_fraction"}
    assert all(isinstance(rec[k], list) for k in ("Mz", "mu", "sigma", "tau_max"))


def assert_results_equal(a: SimulationResult, b: SimulationResult) -> None:
    for name in ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype, name
        assert np.array_equal(x, y), name
    for name in ("controller", "robot", "dt", "joint_names"):
        assert getattr(a, name) == getattr(b, name), name
    assert a.meta == b.meta


def test_save_load_roundtrip_is_lossless(tmp_path):
    original = make_result(257, rng=np.random.default_rng(1))
    path = original.save(tmp_path / "sub" / "run.npz")
    assert path.is_file()
    assert_results_equal(original, SimulationResult.load(path))
    assert not list(path.parent.glob("*.tmp"))  # the atomic write left no temporary file


def test_save_load_roundtrip_of_a_real_run(tmp_path, paper_run_controller1):
    _, result = paper_run_controller1
    loaded = SimulationResult.load(result.save(tmp_path / "c1.npz"))
    assert_results_equal(result, loaded)
    assert loaded.duration == result.duration


def test_truncated(sine_run):
    result, _ = sine_run
    head = result.truncated(10)
    assert head.n == 10 and head.controller == result.controller
    np.testing.assert_array_equal(head.z1, result.z1[:10])


def test_load_errors(tmp_path):
    with pytest.raises(DobacError, match="no result file"):
        SimulationResult.load(tmp_path / "missing.npz")
    junk = tmp_path / "junk.npz"
    np.savez(junk, something=np.zeros(3))
    with pytest.raises(DobacError, match="not a dobac_pin result"):
        SimulationResult.load(junk)
    text = tmp_path / "text.npz"
    text.write_text("hello")
    with pytest.raises(DobacError):
        SimulationResult.load(text)


def test_a_result_saved_before_0_2_loads_with_its_tracking_error(tmp_path):
    """Format 1 stored the tracking error as "e"; it loads as z1."""
    import json

    result = make_result(20, rng=np.random.default_rng(1))
    path = result.save(tmp_path / "new.npz")
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    header = json.loads(str(arrays.pop("header")))
    header["format"] = 1
    arrays["e"] = arrays.pop("z1")
    np.savez(tmp_path / "old.npz", header=json.dumps(header), **arrays)
    old = SimulationResult.load(tmp_path / "old.npz")
    np.testing.assert_array_equal(old.z1, result.z1)


def test_the_command_saves_and_a_file_without_it_loads_with_the_applied_torque(tmp_path):
    """Format 3 stores the controller's command u beside the applied tau; formats 1 and 2
    did not, and load with u = tau (what they stored)."""
    import json

    result = make_result(20, rng=np.random.default_rng(2))
    result.u = result.tau + 1.0
    path = result.save(tmp_path / "new.npz")
    np.testing.assert_array_equal(SimulationResult.load(path).u, result.u)
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    header = json.loads(str(arrays.pop("header")))
    header["format"] = 2
    del arrays["u"]
    np.savez(tmp_path / "old.npz", header=json.dumps(header), **arrays)
    old = SimulationResult.load(tmp_path / "old.npz")
    np.testing.assert_array_equal(old.u, result.tau)
    np.testing.assert_array_equal(old.tau, result.tau)


def test_a_window_shorter_than_one_recorded_sample_is_refused():
    """With every 1000th tick recorded (0.5 s apart), a 0.1 s window holds no sample."""
    study = dp.paper_simulation().with_duration(1.0)
    with pytest.raises(ConfigError, match="shorter than one recorded sample"):
        study.replace(record_every=1000, window=0.1)
    outcome = dp.run(study.replace(record_every=100, controllers=("pd",)))
    result = outcome.results["pd"]
    assert result.duration == pytest.approx(1.0)  # ticks x control period, not the samples'
    with pytest.raises(ConfigError, match="holds no sample"):
        tracking_indices(result, 0.01)


@pytest.mark.parametrize(
    "error",
    [
        dp.ConfigError("k1", -1.0, "must be > 0"),
        dp.RobotNotFound("ur55", ["ur5", "panda"]),
        dp.FloatingBaseError("solo8", "root_joint"),
        dp.DivergenceError(0.5, "joint1", "velocity", 1e4),
    ],
)
def test_errors_keep_their_facts_through_pickling(error):
    """A process pool returns a worker's exception pickled: its facts must survive."""
    import pickle

    back = pickle.loads(pickle.dumps(error))
    assert type(back) is type(error) and str(back) == str(error)
    assert vars(back) == vars(error)


def test_roughness_is_the_rms_of_the_tick_to_tick_change_of_the_applied_torque():
    """By hand on 10 ticks whose last 5 (the window) hold tau = 0, 1, -1, 2, 2 on joint 1
    and a ramp of 0.5 per tick on joint 2: changes (1, -2, 3, 0) and (0.5, 0.5, 0.5, 0.5)."""
    tau = np.zeros((10, 2))
    tau[:5] = 100.0  # outside the window, and the step into it, must not count
    tau[5:, 0] = [0.0, 1.0, -1.0, 2.0, 2.0]
    tau[5:, 1] = 0.5 * np.arange(5)
    result = make_result(10, tau=tau)
    rough = dp.sim.roughness(result, 5 * DT - 1e-12)
    assert rough == pytest.approx([math.sqrt((1 + 4 + 9 + 0) / 4), 0.5])
    record = summary(result, 5 * DT - 1e-12)
    assert record["roughness"] == pytest.approx(rough.tolist())
    assert record["units"]["roughness"] == ["N m", "N m"]
    pd = {"controller": "pd", "roughness": [0.25, 0.1]}
    assert dp.sim.roughness_ratio(record, pd) == pytest.approx(math.sqrt(3.5) / 0.25)
    assert math.isnan(dp.sim.roughness_ratio({"error": "diverged"}, pd))


def test_every_run_record_carries_roughness_and_its_ratio_to_pd():
    spec = dp.paper_simulation().with_duration(0.2).replace(controllers=("dob", "pd"))
    outcome = dp.run(spec, workers=1)
    dob, pd = outcome.records["dob"], outcome.records["pd"]
    assert pd["roughness_ratio"] == 1.0
    assert dob["roughness_ratio"] == pytest.approx(max(dob["roughness"]) / max(pd["roughness"]))
    tau = outcome.results["dob"].tau
    window = tau[outcome.results["dob"].t >= 0.1 - 1e-9]
    expected = np.sqrt((np.diff(window, axis=0) ** 2).mean(axis=0))
    assert dob["roughness"] == pytest.approx(expected.tolist(), rel=1e-12)
    alone = dp.run(spec.replace(controllers=("dob",)), workers=1).records["dob"]
    assert "roughness" in alone and "roughness_ratio" not in alone  # no pd: no ratio
