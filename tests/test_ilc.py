"""Iterative learning control: the zero-phase Q-filter, the error it learns from (aligned
for the sensor's delay), the learning over episodes on the 2-DOF arm and UR5, its state
file, the table's length, and the command line."""

from __future__ import annotations

import numpy as np
import pytest

import dobac_pin as dp
from dobac_pin.cli.app import main
from dobac_pin.control.gains import gain_specs
from dobac_pin.control.ilc import IlcGains, aligned_error, q_filter
from dobac_pin.control.registry import REGISTRY
from dobac_pin.control.state_file import ControllerState
from dobac_pin.exceptions import ConfigError
from dobac_pin.plant.sensors import SensorConfig
from dobac_pin.studies.episodes import run_episodes

DT = 5e-4  # [s]


def test_the_q_filter_is_a_zero_phase_low_pass():
    t = np.arange(8000) * DT
    slow, fast = np.sin(2 * np.pi * 2.0 * t), np.sin(2 * np.pi * 300.0 * t)
    out = q_filter(np.stack((slow, slow + fast), axis=1), 30.0, DT)
    inner = slice(1000, -1000)  # away from the ends
    np.testing.assert_allclose(out[inner, 0], slow[inner], atol=1e-4)  # no lag, no loss
    np.testing.assert_allclose(out[inner, 1], slow[inner], atol=2e-2)  # 300 Hz removed
    # zero phase: the filtered sine's peaks where the input's are
    lag = np.argmax(np.correlate(out[inner, 1], slow[inner], "full")) - (len(slow[inner]) - 1)
    assert lag == 0
    # at -6 dB at its cut-off (forward and backward: the Butterworth's gain squared)
    at_cutoff = np.sin(2 * np.pi * 30.0 * t)
    gain = np.max(np.abs(q_filter(at_cutoff[:, None], 30.0, DT)[inner, 0]))
    assert gain == pytest.approx(0.5, abs=0.01)


def test_the_learned_error_is_aligned_for_the_sensor_delay():
    """A run whose sensors read the true state one tick late: the aligned error is the
    true error (the last row held)."""
    study = dp.paper_simulation()
    arm = study.load_arm()
    reference = study.build_reference(arm)
    plant = dp.Plant(arm, study.plant)
    ctl = dp.make_controller("pd", arm, study.law, reference, 0.2)
    sensor = SensorConfig(noise=0.0, delay=1, actuator_lag=0.0)  # no rounding, one tick late
    r = dp.simulate(plant, ctl, reference, 0.2, sensor=sensor, keep_measured=True)
    e, _ = aligned_error(r, lead=0)
    np.testing.assert_allclose(e[:-1], r.z1[:-1], atol=1e-12)
    assert np.max(np.abs((r.q_m - arm.q_home - r.s_ref) - r.z1)) > 1e-4  # unaligned: not


def curve(robot: str, name: str, duration: float, episodes: int) -> list[float]:
    source = dp.ArmSource(robot)
    arm = source.load()
    spec = dp.spec_for(source, arm).with_duration(duration)
    reference = spec.build_reference(arm)
    plant = dp.Plant(arm, spec.plant)
    ctl = dp.make_controller(name, arm, spec.law, reference, duration, gains=spec.gains)
    done = run_episodes(plant, ctl, reference, duration, episodes, sensor=SensorConfig.realistic())
    return [r["Mz_max"] for r in done.records]


@pytest.mark.parametrize(
    ("robot", "name", "duration"),
    [("two_link_planar", "ilc", 2.0), ("two_link_planar", "ilc_pd", 2.0), ("ur5", "ilc", 1.0)],
)
def test_ilc_lowers_the_error_over_episodes(robot, name, duration):
    mz = curve(robot, name, duration, 5)
    assert mz[4] < 0.5 * mz[0], mz
    assert mz[1] < mz[0] and mz[4] <= 1.2 * min(mz[1:4]), mz  # falls, and stays down


def test_the_learned_table_round_trips_through_its_state_file(tmp_path):
    study = dp.paper_simulation()
    arm = study.load_arm()
    reference = study.build_reference(arm)
    plant = dp.Plant(arm, study.plant)
    ctl = dp.make_controller("ilc", arm, study.law, reference, 0.5)
    run_episodes(plant, ctl, reference, 0.5, 2, sensor=SensorConfig.realistic())
    assert np.any(ctl.table != 0.0)
    path = ControllerState.of(ctl).save(tmp_path / "ilc.npz")
    fresh = dp.make_controller("ilc", arm, study.law, reference, 0.5)
    ControllerState.load(path, like=fresh).apply(fresh, part="learned")
    assert np.array_equal(fresh.table, ctl.table)
    # the table is what the next run tracks with: the same run from either
    a = dp.simulate(plant, ctl, reference, 0.5, keep="learned")
    b = dp.simulate(plant, fresh, reference, 0.5, keep="learned")
    assert np.array_equal(a.q, b.q)
    # a fresh start forgets it, from its first tick: the run is a new controller's
    forgot = dp.simulate(plant, fresh, reference, 0.5)
    assert not np.any(fresh.table)
    new = dp.simulate(
        plant, dp.make_controller("ilc", arm, study.law, reference, 0.5), reference, 0.5
    )
    assert np.array_equal(forgot.q, new.q) and np.array_equal(forgot.tau, new.tau)


def test_a_table_for_another_duration_is_refused():
    study = dp.paper_simulation()
    arm = study.load_arm()
    reference = study.build_reference(arm)
    plant = dp.Plant(arm, study.plant)
    for name in ("ilc", "ilc_pd"):
        ctl = dp.make_controller(name, arm, study.law, reference, 0.2)
        with pytest.raises(ConfigError, match="beyond its 400 rows"):
            dp.simulate(plant, ctl, reference, 0.3)
        with pytest.raises(ConfigError, match="record_every"):
            run_episodes(plant, ctl, reference, 0.2, 2, record_every=2)
        decimated = dp.simulate(plant, ctl, reference, 0.2, record_every=2)
        with pytest.raises(ConfigError, match="every one of the task's 400 ticks"):
            ctl.learn_episode(decimated)


def test_its_gains_are_in_the_house_system():
    specs = {s.name: s for s in gain_specs(IlcGains)}
    assert specs["cutoff"].unit == "Hz" and specs["cutoff"].searchable
    assert specs["learning_gain"].stable_high == 2.0
    assert specs["lead"].integer
    assert REGISTRY["ilc"].learns and not REGISTRY["ilc"].arena
    assert REGISTRY["ilc_pd"].learns and not REGISTRY["ilc_pd"].arena
    with pytest.raises(ConfigError):
        IlcGains(cutoff=-1.0)


def test_ilc_on_the_command_line(tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["simulate", "--robot", "two_link_planar", "--duration", "0.3", "--quiet"]
    argv += ["--controllers", "ilc", "--episodes", "5", "--sensor", "realistic"]
    assert main([*argv, "--save-state", str(tmp_path / "ilc.npz"), "--out", str(out)]) == 0
    assert (tmp_path / "ilc.npz").exists() and (out / "metrics.json").exists()
    capsys.readouterr()
    again = [*argv, "--initial-state", str(tmp_path / "ilc.npz"), "--out", str(tmp_path / "b")]
    assert main(again) == 0
    capsys.readouterr()
    bad = [*argv, "--gain", "ilc.cutoff=-3", "--out", str(tmp_path / "c")]
    assert main(bad) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "cutoff" in err and "Traceback" not in err
    assert not (tmp_path / "c").exists()
