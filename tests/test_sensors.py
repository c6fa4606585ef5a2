"""The sensor and actuator model (dobac_pin/plant/sensors.py), as facts: the encoder's
steps, the delay's shift, the velocity filter's gain against its transfer function, the
actuator lag's step response, the noise's seed, the true state in the log, the loop's two
ticks agreeing, and the refusals.

Most in-loop facts are read through a probe: a controller whose kernel runs the plain
feedback law and then writes what it was given, the measured (q, v), into the ``f_hat``
and ``xi_hat`` columns of its ``out`` (so the log records the measurement itself), or
its command u into ``f_hat`` (to compare the applied torque with it).
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from figure_capture import slider_urdf
from numba import njit
from records import timeless
from test_cli_flags import refused

import dobac_pin as dp
from dobac_pin.cli import build_parser, main
from dobac_pin.cli.options import prepare_run
from dobac_pin.control.base import TrackingController
from dobac_pin.control.law import begin, finish
from dobac_pin.control.layout import F_HAT, XI_HAT, U, out_block
from dobac_pin.exceptions import ConfigError
from dobac_pin.plant.sensors import SensorConfig, SensorModel, gaussian
from dobac_pin.plant.unknowns import E_LIMIT
from dobac_pin.sim.batch import simulate_batch
from dobac_pin.studies.defaults import defaults_for
from dobac_pin.studies.runner import build_run
from dobac_pin.studies.sweep import run_point, run_points
from dobac_pin.studies.toml import apply_toml

DT = 5e-4  # [s] the paper's control period


@njit
def _feedback_alone(P, X, q, v, s, s_dot, s_ddot, M):
    """The law with no estimate (f_hat = xi_hat = 0): the pd controller's torque."""
    nv = v.shape[0]
    begin(P, X, q, v, s, s_dot, s_ddot)
    out_block(X, F_HAT, nv)[:] = 0.0
    out_block(X, XI_HAT, nv)[:] = 0.0
    finish(P, X, M)


@njit
def _measurement_probe(P, X, q, v, s, s_dot, s_ddot, M):
    """The feedback law, then the (q, v) it was given into f_hat, xi_hat."""
    _feedback_alone(P, X, q, v, s, s_dot, s_ddot, M)
    out_block(X, F_HAT, v.shape[0])[:] = q[: v.shape[0]]
    out_block(X, XI_HAT, v.shape[0])[:] = v


@njit
def _command_probe(P, X, q, v, s, s_dot, s_ddot, M):
    """The feedback law, then its command u into f_hat."""
    _feedback_alone(P, X, q, v, s, s_dot, s_ddot, M)
    out_block(X, F_HAT, v.shape[0])[:] = out_block(X, U, v.shape[0])


class MeasurementProbe(TrackingController):
    name = "measurement_probe"
    kernel = staticmethod(_measurement_probe)


class CommandProbe(TrackingController):
    name = "command_probe"
    kernel = staticmethod(_command_probe)


def probe_run(arm, sensor, probe=MeasurementProbe, duration=0.5, spec=None):
    """``probe`` on ``arm`` (the paper's settings, or ``spec``'s) through ``sensor``."""
    spec = spec or dp.paper_simulation()
    reference = spec.build_reference(arm)
    plant = dp.Plant(arm, spec.plant)
    return dp.simulate(plant, probe(arm, spec.law), reference, duration, sensor=sensor)


def rounded(x: np.ndarray, step: float) -> np.ndarray:
    return step * np.rint(x / step)


def slider_arm(folder, effort: float = 50.0):
    """The revolute-prismatic test arm (yaw [rad], slide [m]) and its default spec."""
    arm = dp.load_arm(str(slider_urdf(folder, effort)))
    return arm, defaults_for(arm)


@pytest.fixture(scope="module")
def slider(tmp_path_factory):
    return slider_arm(tmp_path_factory.mktemp("slider"))


# --------------------------------------------------------------------------- encoder


def test_revolute_steps_are_exactly_two_pi_over_counts(two_link):
    counts = 2**10
    step = 2 * np.pi / counts
    result = probe_run(two_link, SensorConfig(counts=counts))
    measured = result.f_hat
    # Each tick reads the true angle of that tick, rounded to the nearest count...
    assert np.array_equal(measured, rounded(result.q, step))
    assert np.all(np.abs(measured - result.q) <= step / 2 + 1e-15)
    # ... and the levels the encoder passes through are one step apart.
    for j in range(two_link.nv):
        levels = np.unique(measured[:, j])
        assert len(levels) >= 5
        np.testing.assert_allclose(np.diff(levels), step, rtol=1e-9)


def test_prismatic_steps_are_one_over_counts_per_metre(slider):
    arm, spec = slider
    counts, per_metre = 2**12, 1e4
    model = SensorModel(SensorConfig(counts=counts, counts_per_metre=per_metre), arm, DT)
    np.testing.assert_array_equal(model.steps, [2 * np.pi / counts, 1 / per_metre])
    result = probe_run(
        arm, SensorConfig(counts=counts, counts_per_metre=per_metre), spec=spec, duration=1.0
    )
    for j, step in enumerate((2 * np.pi / counts, 1 / per_metre)):
        assert np.array_equal(result.f_hat[:, j], rounded(result.q[:, j], step))
        levels = np.unique(result.f_hat[:, j])
        assert len(levels) >= 5
        np.testing.assert_allclose(np.diff(levels), step, rtol=1e-9)


def test_without_counts_the_angle_is_read_as_it_is(two_link):
    result = probe_run(two_link, SensorConfig(), duration=0.1)
    assert np.array_equal(result.f_hat, result.q)


# --------------------------------------------------------------------------- delay


def test_a_delay_of_k_ticks_shifts_the_measurement_by_exactly_k_ticks(two_link):
    """In the loop: the controller at tick k reads the encoder's reading of tick k - d
    (the first reading before that)."""
    d, step = 3, 2 * np.pi / 2**12
    result = probe_run(two_link, SensorConfig(counts=2**12, delay=d))
    read = rounded(result.q, step)  # what the encoder read at each tick
    assert np.array_equal(result.f_hat[d:], read[:-d])
    assert np.array_equal(result.f_hat[:d], np.repeat(read[:1], d, axis=0))


@pytest.mark.parametrize("d", [1, 5])
def test_the_delay_line_shifts_angle_and_velocity_alike(two_link, d):
    """The same input through a model without and one with a delay of d ticks (noise,
    rounding and the filter on): the second's output is the first's, d ticks later."""
    config = SensorConfig(counts=2**14, noise=1e-4, velocity_cutoff=150.0, seed=7)
    now = SensorModel(config, two_link, DT)
    later = SensorModel(config.replace(delay=d), two_link, DT)
    t = np.arange(400) * DT
    Y = np.stack([0.3 * np.sin(7 * t), 0.2 * np.cos(5 * t)], axis=1)
    out_now, out_later = [], []
    for k, y in enumerate(Y):
        out_now.append(np.concatenate(now.measure(k, y, [2.1, 0.0])))
        out_later.append(np.concatenate(later.measure(k, y, [2.1, 0.0])))
    out_now, out_later = np.array(out_now), np.array(out_later)
    assert np.array_equal(out_later[d:], out_now[:-d])
    assert np.array_equal(out_later[:d], np.repeat(out_now[:1], d, axis=0))


# --------------------------------------------------------------------------- velocity


def discrete_velocity_gain(f: float, fc: float, dt: float) -> complex:
    """D(z) H(z) at z = e^{j w dt}: the backward difference (1 - z^-1) / dt and the
    low-pass alpha / (1 - (1 - alpha) z^-1), alpha = 1 - exp(-2 pi fc dt)."""
    alpha = -math.expm1(-2 * math.pi * fc * dt)
    z = np.exp(1j * 2 * math.pi * f * dt)
    return (1 - 1 / z) / dt * alpha / (1 - (1 - alpha) / z)


def continuous_velocity_gain(f: float, fc: float) -> complex:
    w = 2 * math.pi * f
    return 1j * w / (1 + 1j * w / (2 * math.pi * fc))


@pytest.mark.parametrize("f", [20.0, 100.0, 400.0])
def test_the_velocity_filter_has_its_transfer_functions_gain(two_link, f):
    """A sine angle of amplitude A at f [Hz], read exactly: in steady state the velocity
    is A |D H| sin(w t + arg D H), within 1 % (the requirement) and in fact to 1e-9.
    The continuous j w / (1 + j w / wc) is within 0.14 % of it up to 400 Hz (the
    difference's droop and the discrete pole's lead nearly cancel)."""
    fc, A = 200.0, 0.01
    w = 2 * math.pi * f
    model = SensorModel(SensorConfig(velocity_cutoff=fc), two_link, DT)
    t = np.arange(6000) * DT
    v = np.array(
        [model.measure(k, [A * np.sin(w * tk), 0.0], [A * w, 0.0])[1][0] for k, tk in enumerate(t)]
    )
    keep = t >= 1.0  # 2000 ticks: the start's transient ((1 - alpha)^2000) long gone
    basis = np.stack([np.sin(w * t[keep]), np.cos(w * t[keep])], axis=1)
    (a, b), *_ = np.linalg.lstsq(basis, v[keep], rcond=None)
    measured = (a + 1j * b) / A  # the gain: v = A Im(G e^{j w t}) = A (Re G sin + Im G cos)
    expected = discrete_velocity_gain(f, fc, DT)
    assert abs(abs(measured) / abs(expected) - 1) < 0.01
    np.testing.assert_allclose(abs(measured), abs(expected), rtol=1e-9)
    np.testing.assert_allclose(np.angle(measured), np.angle(expected), atol=1e-9)
    assert abs(abs(expected) / abs(continuous_velocity_gain(f, fc)) - 1) < 1.4e-3


def test_the_loop_filters_the_difference_of_measured_angles(two_link):
    """In the loop: v_m[0] = the true v(0), then v_m[k] = v_m[k-1] + alpha ((q_m[k] -
    q_m[k-1]) / dt - v_m[k-1]), to the last bit."""
    config = SensorConfig(counts=2**14, velocity_cutoff=200.0)
    result = probe_run(two_link, config)
    alpha = SensorModel(config, two_link, DT).alpha
    assert alpha == -math.expm1(-2 * math.pi * 200.0 * DT)
    q_m, v_m = result.f_hat, result.xi_hat
    expected = np.empty_like(v_m)
    expected[0] = result.v[0]
    for k in range(1, len(v_m)):
        raw = (q_m[k] - q_m[k - 1]) / DT
        expected[k] = expected[k - 1] + alpha * (raw - expected[k - 1])
    assert np.array_equal(v_m, expected)
    assert not np.array_equal(v_m, result.v)  # the controller never reads the true velocity


def test_a_continuous_joint_reads_the_short_way_round():
    """An angle crossing +-pi: the measured velocity is the small step, not 2 pi / dt."""
    arm = dp.load_arm("double_pendulum_continuous")
    model = SensorModel(SensorConfig(counts=2**16), arm, DT)
    angles = [np.pi - 2e-3, np.pi - 1e-3, -np.pi + 1e-4, -np.pi + 1.1e-3]
    speeds = [model.measure(k, [y, 0.0], [2.0, 0.0])[1][0] for k, y in enumerate(angles)]
    step = 2 * np.pi / 2**16
    for k in range(1, len(angles)):
        dy = np.angle(np.exp(1j * (rounded(angles[k], step) - rounded(angles[k - 1], step))))
        assert speeds[k] == pytest.approx(dy / DT, rel=1e-9)
    assert max(abs(s) for s in speeds) < 5.0


def test_a_sensed_run_on_continuous_joints_tracks_across_pi():
    """The stepper tick: the sensors read the joint angles, the controller the
    configuration rebuilt from them."""
    arm = dp.load_arm("double_pendulum_continuous")
    swings = dp.RampedSine(amplitude=(4.0, -4.0), omega=(0.4, 0.5), nv=2)  # past +-pi
    spec = defaults_for(arm).replace(reference=swings)
    step = 2 * np.pi / 2**12
    result = probe_run(arm, SensorConfig(counts=2**12), spec=spec, duration=5.0)
    # The probe logs the coordinates about home the law was given: the measured angles.
    true = np.array([arm.coordinates(q) for q in result.q])
    error = np.angle(np.exp(1j * (result.f_hat - true)))
    assert np.abs(error).max() <= step / 2 + 1e-9
    # The velocity (the raw difference here) is off by at most a count per tick, never
    # by a turn (2 pi / dt = 12566 rad/s) where an angle wraps.
    assert np.abs(result.xi_hat - result.v).max() <= step / DT + np.abs(result.v).max()
    assert np.ptp(true, axis=0).min() > 2 * np.pi - 0.5  # both joints went round


# --------------------------------------------------------------------------- noise and seed


def _splitmix64(x: int) -> int:
    m = 2**64 - 1
    z = (x + 0x9E3779B97F4A7C15) & m
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & m
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & m
    return z ^ (z >> 31)


def _gaussian(seed: int, k: int, j: int) -> float:
    """The generator's definition, in Python integers."""
    h = _splitmix64(_splitmix64(_splitmix64(seed) ^ k) ^ j)
    g = _splitmix64(h)
    u1, u2 = ((h >> 11) + 1) * 2.0**-53, (g >> 11) * 2.0**-53
    return math.sqrt(-2 * math.log(u1)) * math.cos(2 * math.pi * u2)


def test_the_noise_is_splitmix64_of_seed_tick_and_joint_through_box_muller():
    for seed, k, j in [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1), (2**64 - 1, 12345, 6)]:
        assert gaussian(np.uint64(seed), k, j) == _gaussian(seed, k, j)
    z = np.array([gaussian(np.uint64(3), k, 1) for k in range(100_000)])
    assert abs(z.mean()) < 4 / np.sqrt(len(z))
    assert abs(z.std() - 1) < 0.01
    assert abs(np.corrcoef(z[:-1], z[1:])[0, 1]) < 0.02  # tick after tick: independent


def test_the_noise_in_a_run_is_that_of_its_seed_tick_and_joint(two_link):
    sigma, seed = 1e-3, 11
    result = probe_run(two_link, SensorConfig(noise=sigma, seed=seed), duration=0.1)
    for k in (0, 1, 57, 199):
        for j in range(2):
            assert result.f_hat[k, j] == result.q[k, j] + sigma * _gaussian(seed, k, j)


def test_the_same_seed_gives_the_same_run_and_another_seed_another():
    spec = (
        dp.paper_simulation()
        .with_duration(0.5)
        .replace(controllers=("dobac",), sensor=SensorConfig.realistic())
    )
    a = dp.run(spec, workers=1).results["dobac"]
    b = dp.run(spec, workers=1).results["dobac"]
    c = dp.run(spec.replace(sensor=spec.sensor.replace(seed=1)), workers=1).results["dobac"]
    for name in ("q", "v", "tau", "f_hat", "xi_hat", "lumped_true"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert not np.array_equal(a.tau, c.tau) and not np.array_equal(a.q, c.q)
    assert a.meta["sensor"] == SensorConfig.realistic().record()


# --------------------------------------------------------------------------- actuator


def test_the_actuator_lags_a_step_by_the_discrete_first_order_law(two_link):
    T = 2e-3  # [s]
    model = SensorModel(SensorConfig(actuator_lag=T), two_link, DT)
    beta = -math.expm1(-DT / T)
    assert model.beta == beta
    u0, u1, m = np.array([1.0, -2.0]), np.array([5.0, 3.0]), 10
    taus = np.array([model.actuate(k, u0 if k < m else u1).copy() for k in range(60)])
    assert np.array_equal(taus[:m], np.repeat(u0[None], m, axis=0))  # it starts at the command
    j = np.arange(60 - m)[:, None]
    # After the step, the held torque is the continuous lag's value at the tick's end.
    np.testing.assert_allclose(
        taus[m:], u1 + (u0 - u1) * np.exp(-(j + 1) * DT / T), rtol=1e-12, atol=1e-12
    )


def test_the_loop_applies_the_lagged_command(two_link):
    config = SensorConfig(actuator_lag=1e-3)
    result = probe_run(two_link, config, probe=CommandProbe)
    beta, u, tau = SensorModel(config, two_link, DT).beta, result.f_hat, result.tau
    assert np.array_equal(tau[0], u[0])
    assert np.array_equal(tau[1:], tau[:-1] + beta * (u[1:] - tau[:-1]))
    assert not result.saturated.any()  # differing from the command is not clipping


def test_a_lagged_torque_at_the_limit_is_clipping(tmp_path):
    """With a lag, the saturation flag is the controller's clip or the torque at the
    actuators' limit (not every tick, where it differs from the command). Here the
    controller does not clip (its limits off), the plant's actuators do."""
    arm, spec = slider_arm(tmp_path, effort=1.0)
    spec = spec.replace(law=spec.law.replace(torque_limits=False))
    result = probe_run(arm, SensorConfig(actuator_lag=1e-3), spec=spec, duration=1.0)
    limit = dp.Plant(arm, spec.plant).E[E_LIMIT]
    at_limit = np.any(np.abs(result.tau) >= limit, axis=1)
    assert np.array_equal(result.saturated, at_limit)
    assert 0 < result.saturated.mean() < 1


# --------------------------------------------------------------------------- the loop


@pytest.fixture(scope="module")
def sensed_runs():
    """dobac, pd and oracle on the paper's arm through the realistic sensors, fused and
    on the stepper: {name: (fused result, stepper result, plant)}."""
    spec = dp.paper_simulation()
    arm = spec.load_arm()
    runs = {}
    for name in ("dobac", "pd", "oracle"):
        pair = []
        for fused in (True, False):
            plant, controller, reference = build_run(spec, name, arm)
            pair.append(
                dp.simulate(
                    plant, controller, reference, 0.5, fused=fused, sensor=SensorConfig.realistic()
                )
            )
        runs[name] = (*pair, plant)
    return runs


@pytest.mark.parametrize("name", ["dobac", "pd", "oracle"])
def test_the_fused_and_the_stepper_tick_agree_to_the_last_bit(sensed_runs, name):
    fused, stepped, _ = sensed_runs[name]
    for field in dp.sim.ARRAYS:
        assert np.array_equal(getattr(fused, field), getattr(stepped, field)), field


def test_a_sensed_run_logs_the_true_state_and_the_applied_torque(sensed_runs):
    """Replaying the logged torque through the plant gives the logged states; the logged
    f + d is v' - M_nom(q)^-1 tau at the true state."""
    result, _, plant = sensed_runs["dobac"]
    stepper = plant.stepper(DT)
    stepper.load(result.q[0], result.v[0])
    arm = plant.arm
    for k in range(len(result.t) - 1):
        a0 = stepper.advance(result.t[k], result.tau[k])
        assert np.array_equal(stepper.q, result.q[k + 1])
        assert np.array_equal(stepper.v, result.v[k + 1])
        if k % 97 == 0:
            truth = a0 - np.linalg.solve(arm.mass_matrix(result.q[k]), result.tau[k])
            np.testing.assert_allclose(result.lumped_true[k], truth, rtol=1e-9, atol=1e-9)


def test_sensing_is_off_by_default_and_recorded_when_on(sensed_runs):
    ideal = dp.paper_simulation()
    arm = ideal.load_arm()
    plant, controller, reference = build_run(ideal, "dobac", arm)
    truth = dp.simulate(plant, controller, reference, 0.5)
    sensed = sensed_runs["dobac"][0]
    assert "sensor" not in truth.meta and sensed.meta["sensor"]["delay"] == 1
    assert not np.array_equal(truth.tau, sensed.tau)


# --------------------------------------------------------------------------- refusals

BAD = [
    ("counts", 1),
    ("counts", 1.5),
    ("counts", True),
    ("counts", 2**54),
    ("counts_per_metre", 0),
    ("counts_per_metre", -1.0),
    ("counts_per_metre", math.nan),
    ("counts_per_metre", "1e6"),
    ("noise", -1e-5),
    ("noise", math.inf),
    ("noise", math.nan),
    ("velocity_cutoff", 0.0),
    ("velocity_cutoff", -5.0),
    ("velocity_cutoff", math.inf),
    ("delay", -1),
    ("delay", 1001),
    ("delay", 1.0),
    ("actuator_lag", -1e-3),
    ("actuator_lag", math.nan),
    ("seed", -1),
    ("seed", 2**64),
    ("seed", 0.5),
]


@pytest.mark.parametrize("field, value", BAD, ids=[f"{f}={v!r}" for f, v in BAD])
def test_a_bad_sensor_setting_is_refused(field, value):
    with pytest.raises(ConfigError) as err:
        SensorConfig(**{field: value})
    assert err.value.field == field


def test_a_cutoff_at_or_above_nyquist_is_refused_where_dt_is_known(two_link):
    at = SensorConfig(velocity_cutoff=1 / (2 * DT))
    with pytest.raises(ConfigError, match="Nyquist"):
        SensorModel(at, two_link, DT)
    with pytest.raises(ConfigError, match="sensor.velocity_cutoff.*Nyquist"):
        dp.paper_simulation().replace(sensor=at)
    SensorModel(at.replace(velocity_cutoff=999.0), two_link, DT)
    with pytest.raises(ConfigError, match="SensorConfig"):
        dp.paper_simulation().replace(sensor={"delay": 1})


def test_batches_refuse_a_sensor_and_sweeps_run_those_points_alone(two_link):
    spec = dp.paper_simulation().with_duration(0.2).replace(sensor=SensorConfig.realistic())
    plant, controller, reference = build_run(spec, "pd", two_link)
    with pytest.raises(ConfigError, match="batched rollouts read the true state"):
        simulate_batch([plant], [controller], reference, 0.2, sensor=spec.sensor)
    points = [{"controller": "pd", "payload": 0.0}, {"controller": "pd", "payload": 0.5}]
    assert [timeless(r) for r in run_points(spec, None, points)] == [
        timeless(run_point(spec, None, p)) for p in points
    ]


# --------------------------------------------------------------------------- TOML and CLI


def test_toml_sensor_table_takes_a_preset_and_fields():
    spec = dp.paper_simulation()
    sensed = apply_toml(spec, {"sensor": {"preset": "realistic", "delay": 3}})
    assert sensed.sensor == SensorConfig.realistic().replace(delay=3)
    plain = apply_toml(spec, {"sensor": {"noise": 1e-4, "counts": 4096}})
    assert plain.sensor == SensorConfig(noise=1e-4, counts=4096)
    assert apply_toml(spec, {}).sensor is None


@pytest.mark.parametrize(
    "table, fragment",
    [
        ({"delay": -1}, "sensor.delay"),
        ({"counts": 1.5}, "sensor.counts"),
        ({"preset": "cheap"}, "sensor.preset"),
        ({"bogus": 1}, "bogus"),
        ({"delay": 1.0}, "sensor.delay"),
        ({"velocity_cutoff": 1500.0}, "Nyquist"),
    ],
)
def test_toml_refuses_a_bad_sensor_table(table, fragment):
    with pytest.raises(ConfigError, match=fragment):
        apply_toml(dp.paper_simulation(), {"sensor": table})


SIMULATE = ["simulate", "--robot", "two_link_planar", "--quiet"]


@pytest.mark.parametrize(
    "flags, expected",
    [
        ([], None),
        (["--sensor", "ideal"], None),
        (["--sensor", "realistic"], SensorConfig.realistic()),
        (
            ["--sensor", "realistic", "--delay", "2", "--sensor-seed", "5"],
            SensorConfig.realistic().replace(delay=2, seed=5),
        ),
        (["--encoder-counts", "4096"], SensorConfig(counts=4096)),
        (
            ["--sensor-noise", "1e-4", "--velocity-cutoff", "100", "--actuator-lag", "0.002"],
            SensorConfig(noise=1e-4, velocity_cutoff=100.0, actuator_lag=0.002),
        ),
    ],
)
def test_the_command_line_sets_the_sensor_model(flags, expected):
    _, spec, _ = prepare_run(build_parser().parse_args([*SIMULATE, *flags]))
    assert spec.sensor == expected


def test_flags_override_a_toml_sensor_table(tmp_path):
    toml = tmp_path / "s.toml"
    toml.write_text('[sensor]\npreset = "realistic"\ndelay = 4\n')
    args = build_parser().parse_args([*SIMULATE, "--config", str(toml), "--actuator-lag", "0"])
    _, spec, _ = prepare_run(args)
    assert spec.sensor == SensorConfig.realistic().replace(delay=4, actuator_lag=0.0)
    args = build_parser().parse_args([*SIMULATE, "--config", str(toml), "--sensor", "ideal"])
    assert prepare_run(args)[1].sensor is None


@pytest.mark.parametrize(
    "flags, fragments",
    [
        (["--delay", "-1"], ("--delay", "0 to 1000")),
        (["--delay", "x"], ("--delay", "an integer")),
        (["--encoder-counts", "1"], ("--encoder-counts", "2 to")),
        (["--sensor-noise", "nan"], ("--sensor-noise", "finite")),
        (["--sensor-noise", "-1"], ("--sensor-noise", "0 to 1")),
        (["--velocity-cutoff", "1000"], ("--velocity-cutoff", "Nyquist")),
        (["--velocity-cutoff", "400", "--dt", "0.002"], ("--velocity-cutoff", "250 Hz")),
        (["--actuator-lag", "-1"], ("--actuator-lag", "0 to 60")),
        (["--sensor-seed", "-3"], ("--sensor-seed", "0 to")),
        (["--sensor", "perfect"], ("--sensor", "invalid choice")),
        (["--model-error", "0.95"], ("--model-error", "0 to 0.9")),
        (["--model-error", "x"], ("--model-error", "a number")),
        (["--model-error-seed", "-1"], ("--model-error-seed", ">= 0")),
        (["--model-error-seed", "1.5"], ("--model-error-seed", "an integer")),
    ],
)
def test_the_command_line_refuses_bad_sensor_and_model_error_values(
    tmp_path, monkeypatch, capsys, flags, fragments
):
    monkeypatch.chdir(tmp_path)
    refused([*SIMULATE, "--duration", "0.1", "--out", "o", *flags], capsys, *fragments)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "flags, sensor, model_error",
    [
        (
            ["--sensor", "realistic", "--delay", "2"],
            SensorConfig.realistic().replace(delay=2).record(),
            None,
        ),
        (["--model-error", "0.25", "--model-error-seed", "3"], None, {"relative": 0.25, "seed": 3}),
    ],
)
def test_simulate_records_sensor_and_model_error_in_metrics_and_results(
    tmp_path, capsys, flags, sensor, model_error
):
    out = tmp_path / "o"
    code = main([*SIMULATE, "--controllers", "pd", "--duration", "0.2", "--out", str(out), *flags])
    assert code == 0, capsys.readouterr().err
    metrics = json.loads((out / "metrics.json").read_text())
    assert (metrics["sensor"], metrics["model_error"]) == (sensor, model_error)
    meta = dp.SimulationResult.load(out / "pd.npz").meta
    assert (meta.get("sensor"), meta.get("model_error")) == (sensor, model_error)


def test_sweep_takes_the_sensor_flags(tmp_path, capsys):
    out = tmp_path / "s"
    code = main(
        [
            "sweep",
            "--robot",
            "two_link_planar",
            "--grid",
            "payload=0,0.5",
            "--controllers",
            "pd",
            "--duration",
            "0.2",
            "--workers",
            "1",
            "--out",
            str(out),
            "--quiet",
            "--sensor",
            "realistic",
        ]
    )
    assert code == 0, capsys.readouterr().err
    records = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    assert len(records) == 2 and all("result" in r for r in records)


def test_the_examples_of_docs_sensors_run(tmp_path, monkeypatch):
    """docs/sensors.md: its TOML tables load, its Python runs (made short)."""
    doc = (Path(__file__).resolve().parents[1] / "docs" / "sensors.md").read_text()
    (toml,) = re.findall(r"^```toml\n(.*?)^```$", doc, flags=re.S | re.M)
    path = tmp_path / "s.toml"
    path.write_text(toml)
    spec = apply_toml(dp.paper_simulation(), dp.load_toml(path))
    assert spec.sensor == SensorConfig.realistic().replace(delay=2)
    assert spec.model_error is not None and spec.model_error.relative == 0.2
    (python,) = re.findall(r"^```python\n(.*?)^```$", doc, flags=re.S | re.M)
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(python.replace("with_duration(10.0)", "with_duration(0.2)"), namespace)  # noqa: S102
    outcome = namespace["outcome"]
    assert all(r.meta["sensor"]["delay"] == 1 for r in outcome.results.values())


def test_the_sensor_benchmark_writes_valid_json(tmp_path):
    """benchmarks/sensors.py --quick: every case measured (no timing is asserted)."""
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    out = tmp_path / "bench.json"
    proc = subprocess.run(
        [sys.executable, str(root / "benchmarks" / "sensors.py"), "--quick", "--json", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    ticks = json.loads(out.read_text())["tick_us"]
    assert len(ticks) == 2 * 3 * 3 and all(v > 0 for v in ticks.values())


def test_a_sensed_run_reports_the_arms_true_error_not_the_measured_one(two_link):
    """The indices are of where the arm was: with a 32-tick delay the controller tracks a
    measurement 16 ms old, and the true error q - q_ref (not the error it measured) is
    what result.z1, Mz and the arena report; the measured one differs by about the
    delay times the reference's rate."""
    spec = dp.paper_simulation().with_duration(2.0)
    sensor = SensorConfig(delay=32)
    plant, controller, reference = build_run(spec, "dobac_model", two_link)
    r = dp.simulate(plant, controller, reference, spec.duration, sensor=sensor)
    np.testing.assert_array_equal(r.z1, (r.q - two_link.q_home) - r.s_ref)
    measured = r.z1 - (r.q - r.q_ref)  # the true error, so this is zero
    assert not measured.any()
    # the controller's own (measured) error lags the true one by the delay
    plant, controller, reference = build_run(spec, "dobac_model", two_link)
    ideal = dp.simulate(plant, controller, reference, spec.duration)
    late = r.t >= 1.0
    assert np.abs(r.z1[late]).max() > 2 * np.abs(ideal.z1[late]).max()


@pytest.mark.parametrize(
    "field, value",
    [("noise", 1e300), ("noise", 2.0), ("actuator_lag", 1e300), ("actuator_lag", 61.0)],
)
def test_absurd_noise_and_lag_are_refused(field, value):
    with pytest.raises(ConfigError, match=field):
        SensorConfig(**{field: value})


def test_sensor_ideal_with_a_sensor_flag_is_refused(tmp_path, capsys):
    from dobac_pin.cli.app import main

    code = main(
        [
            "simulate",
            "--robot",
            "two_link_planar",
            "--duration",
            "0.2",
            "--quiet",
            "--sensor",
            "ideal",
            "--delay",
            "3",
            "--out",
            str(tmp_path / "o"),
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and "--delay" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_a_start_time_beyond_whole_ticks_is_refused(two_link):
    spec = dp.paper_simulation().with_duration(0.2)
    plant, controller, reference = build_run(spec, "pd", two_link)
    with pytest.raises(ConfigError, match="t0"):
        dp.simulate(plant, controller, reference, 0.2, t0=1e300)
