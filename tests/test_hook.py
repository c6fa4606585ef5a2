"""The feed-forward and correction hook (SimOptions feedforward/correction, the
controller's schedule, compute(feedforward=, correction=)) and the measured state a run
keeps (keep_measured: q_m, v_m), saved and loaded with the result."""

from __future__ import annotations

import numpy as np
import pytest

import dobac_pin as dp
from dobac_pin.control.law import feedforward_block
from dobac_pin.exceptions import ConfigError, ResultFileError
from dobac_pin.plant.sensors import SensorConfig
from dobac_pin.sim.result_file import ARRAYS

T = 0.3  # [s]


@pytest.fixture(scope="module")
def setting():
    study = dp.paper_simulation()
    arm = study.load_arm()
    reference = study.build_reference(arm)
    plant = dp.Plant(arm, study.plant)
    return study, arm, reference, plant


def make(setting, name="pd", duration=T):
    study, arm, reference, _ = setting
    return dp.make_controller(name, arm, study.law, reference, duration)


def table(n, nv, rng):
    return rng.normal(0.0, 0.5, (n, nv))


def test_the_feed_forward_reaches_the_torque_exactly(setting, rng):
    """compute(): u with ff minus u without is ff (a pd law far from its limits)."""
    _, arm, reference, _ = setting
    ctl = make(setting)
    ref = reference.sample(0.1)
    q, v = arm.configuration(ref.s + 0.01), ref.s_dot + 0.02
    tau_ff = rng.normal(0.0, 1.0, arm.nv)
    ctl.reset(0.1, q, v)
    u0 = ctl.compute(0.1, q, v, ref)
    u1 = ctl.compute(0.1, q, v, ref, feedforward=tau_ff)
    np.testing.assert_allclose(u1 - u0, tau_ff, rtol=0, atol=1e-12)
    ctl.set_feedforward(None)
    assert np.array_equal(ctl.compute(0.1, q, v, ref), u0)  # off again: the same law
    assert np.array_equal(feedforward_block(ctl.X, arm.nv), np.zeros(arm.nv))


def test_a_simulated_feed_forward_reaches_the_first_tick_torque(setting, rng):
    _, arm, reference, plant = setting
    ctl = make(setting)
    r0 = dp.simulate(plant, ctl, reference, T)
    ff = table(r0.n, arm.nv, rng)
    r1 = dp.simulate(plant, ctl, reference, T, feedforward=ff)
    np.testing.assert_allclose(r1.u[0] - r0.u[0], ff[0], rtol=0, atol=1e-12)
    assert not np.array_equal(r1.q[-1], r0.q[-1])
    assert not ctl.X[-1]  # the table was the run's: the hook is off after it


def test_a_zero_table_changes_no_number(setting):
    _, arm, reference, plant = setting
    ctl = make(setting, "adrc")
    r0 = dp.simulate(plant, ctl, reference, T)
    r1 = dp.simulate(plant, ctl, reference, T, feedforward=np.zeros((r0.n, arm.nv)))
    assert np.array_equal(r0.q, r1.q) and np.array_equal(r0.u, r1.u)


@pytest.mark.parametrize("name", ["pd", "adrc"])
def test_fused_and_stepper_ticks_agree_with_a_feed_forward_and_a_correction(setting, rng, name):
    _, arm, reference, plant = setting
    ctl = make(setting, name)
    n = int(round(T / ctl.dt))
    ff, ds = table(n, arm.nv, rng), 1e-3 * table(n, arm.nv, rng)
    runs = [
        dp.simulate(plant, ctl, reference, T, feedforward=ff, correction=(ds,), fused=fused)
        for fused in (True, False)
    ]
    for series in ("q", "v", "u", "tau", "z1", "lumped_true"):
        assert np.array_equal(getattr(runs[0], series), getattr(runs[1], series)), series


def test_a_correction_shifts_the_tracked_reference(setting):
    """The oracle cancels f + d exactly: with s + c tracked, the task's error goes to c
    (from -c at the start, at the law's slowest rate k2 = 10 /s: e^-20 left after 2 s)."""
    study, arm, reference, plant = setting
    ctl = dp.make_controller("oracle", arm, study.law, reference, 2.0, plant=plant)
    n = int(round(2.0 / ctl.dt))
    c = np.array([0.02, -0.01])  # [rad]
    r = dp.simulate(plant, ctl, reference, 2.0, correction=np.tile(c, (n, 1)))
    plain = dp.simulate(plant, ctl, reference, 2.0)
    np.testing.assert_allclose(r.z1[-1], c, atol=2e-5)  # the oracle's own error: 8e-6
    np.testing.assert_allclose(r.z1[-1] - plain.z1[-1], c, atol=1e-7)
    assert np.array_equal(r.s_ref, plain.s_ref)  # the result's reference is the task's


def test_compute_with_a_correction_is_the_shifted_reference(setting):
    _, arm, reference, _ = setting
    ref = reference.sample(0.2)
    q, v = arm.configuration(ref.s), ref.s_dot
    ds = dp.ReferenceSample(np.array([1e-3, 2e-3]), np.array([0.1, 0.0]), np.array([1.0, -1.0]))
    a, b = make(setting, "adrc"), make(setting, "adrc")
    a.reset(0.2, q, v)
    b.reset(0.2, q, v)
    shifted = dp.ReferenceSample(ref.s + ds.s, ref.s_dot + ds.s_dot, ref.s_ddot + ds.s_ddot)
    assert np.array_equal(a.compute(0.2, q, v, ref, correction=ds), b.compute(0.2, q, v, shifted))


def test_tables_of_another_shape_are_refused(setting):
    _, arm, reference, plant = setting
    ctl = make(setting)
    n = int(round(T / ctl.dt))
    with pytest.raises(ConfigError, match=r"feedforward.*\(n, nv\)"):
        dp.simulate(plant, ctl, reference, T, feedforward=np.zeros((n - 1, arm.nv)))
    with pytest.raises(ConfigError, match="correction"):
        dp.simulate(plant, ctl, reference, T, correction=np.zeros((n, arm.nv + 1)))
    bad = np.zeros((n, arm.nv))
    bad[3, 1] = np.nan
    with pytest.raises(ConfigError, match="finite"):
        dp.simulate(plant, ctl, reference, T, feedforward=bad)
    with pytest.raises(ConfigError, match="feedforward"):
        ctl.set_feedforward(np.zeros(arm.nv + 1))


def test_the_measured_state_is_the_delayed_quantised_true_state(setting):
    _, arm, reference, plant = setting
    counts = 2**16
    delta = 2 * np.pi / counts  # [rad] per count
    sensor = SensorConfig(counts=counts, noise=0.0, delay=1, actuator_lag=0.0)
    ctl = make(setting)
    r = dp.simulate(plant, ctl, reference, T, sensor=sensor, keep_measured=True)
    assert r.q_m.shape == r.q.shape and r.v_m.shape == r.v.shape

    def rounded(q):
        return delta * np.round(q / delta)

    # read at tick k: the true q of tick k - 1, to the nearest count
    np.testing.assert_allclose(r.q_m[1:], rounded(r.q[:-1]), rtol=0, atol=1e-12)
    assert np.mean(np.any(r.q_m[1:] != rounded(r.q[1:]), axis=1)) > 0.5  # not the tick's own
    assert dp.simulate(plant, ctl, reference, T, sensor=sensor).q_m is None  # off by default
    assert dp.simulate(plant, ctl, reference, T, keep_measured=True).q_m is None  # no sensors


def test_the_measured_state_is_saved_loaded_and_checked(setting, tmp_path):
    _, arm, reference, plant = setting
    ctl = make(setting)
    r = dp.simulate(plant, ctl, reference, T, sensor=SensorConfig.realistic(), keep_measured=True)
    back = dp.SimulationResult.load(r.save(tmp_path / "r.npz"))
    assert np.array_equal(back.q_m, r.q_m) and np.array_equal(back.v_m, r.v_m)
    half = dp.SimulationResult.load(r.save(tmp_path / "half.npz", every=2))
    assert np.array_equal(half.q_m, r.q_m[::2])
    assert np.array_equal(r.truncated(5).v_m, r.v_m[:5])
    # a file without them (an older one) loads, measured() then the true state
    older = {name: getattr(r, name) for name in ARRAYS}
    plain = dp.SimulationResult(
        **older,
        controller=r.controller,
        robot=r.robot,
        dt=r.dt,
        meta=r.meta,
        joint_names=r.joint_names,
    )
    loaded = dp.SimulationResult.load(plain.save(tmp_path / "plain.npz"))
    assert loaded.q_m is None and loaded.measured()[0] is loaded.q
    # one without the other, or a non-finite one, is refused
    lone = dp.SimulationResult(
        **older, q_m=r.q_m, robot=r.robot, dt=r.dt, meta=r.meta, joint_names=r.joint_names
    )
    with pytest.raises(ConfigError, match="q_m and v_m"):
        lone.save(tmp_path / "lone.npz")
    members = dict(np.load(tmp_path / "r.npz"))
    np.savez(tmp_path / "edited.npz", **{**members, "v_m": r.v_m[:-1]})
    with pytest.raises(ResultFileError, match="v_m"):
        dp.SimulationResult.load(tmp_path / "edited.npz")


def test_a_batch_refuses_a_controller_with_a_table_of_its_own(setting):
    study, arm, reference, plant = setting
    ilc = dp.make_controller("ilc", arm, study.law, reference, T)
    with pytest.raises(ConfigError, match="ILC"):
        dp.simulate_batch([plant], [ilc], reference, T)


@pytest.mark.parametrize(
    "bad",
    ["abc", {"a": 1}, np.ones((4, 2), dtype=complex), np.array([["x", "y"]] * 4, dtype=object)],
)
def test_a_table_of_no_real_numbers_is_refused_in_each_entry_point(bad):
    """Text, a mapping, complex or object entries: a ConfigError naming the option, never
    a numpy error nor a silent cast."""
    from dobac_pin._validation import real_array

    with pytest.raises(ConfigError, match="feedforward.*real numbers"):
        real_array("feedforward", bad)
    arm = dp.load_arm("two_link_planar")
    ctl = dp.make_controller("pd", arm, dp.LawConfig(), dp.RampedSine((0.1, 0.1)), 1.0)
    with pytest.raises(ConfigError, match="real numbers"):
        ctl.set_feedforward(bad)
