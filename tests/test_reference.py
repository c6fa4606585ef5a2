"""dobac_pin.reference: exact derivatives of RampedSine and the paper's references."""

from __future__ import annotations

import math

import numpy as np
import pytest

import dobac_pin as dp
from dobac_pin import ConfigError, RampedSine
from dobac_pin.reference import reference_range

REFERENCES = {
    "paper_simulation": dp.paper_simulation().reference,
    "paper_payload": dp.paper_payload().reference,
    "general": RampedSine(
        amplitude=(0.6, -1.2, 0.3),
        omega=(3.14, 1.0, 7.0),
        phase=(0.4,),
        bias=(0.1, 0.0, -0.2),
        ramp_time=0.4,
    ),
}


@pytest.mark.parametrize("name", REFERENCES)
def test_derivatives_match_finite_differences(name):
    ref, h = REFERENCES[name], 1e-5
    for t in np.linspace(0.01, 6.0, 13):
        now, before, after = ref.sample(t), ref.sample(t - h), ref.sample(t + h)
        scale_s = max(1.0, np.abs(now.s_dot).max())
        np.testing.assert_allclose(now.s_dot, (after.s - before.s) / (2 * h), atol=1e-8 * scale_s)
        scale = max(1.0, np.abs(now.s_ddot).max())
        fd = (after.s_dot - before.s_dot) / (2 * h)
        np.testing.assert_allclose(now.s_ddot, fd, atol=1e-7 * scale)


@pytest.mark.parametrize("name", REFERENCES)
def test_sample_and_sample_many_agree(name):
    """One compiled formula serves both; the samples do not alias one another."""
    ref = REFERENCES[name]
    ts = np.linspace(0.0, 5.0, 11)
    many = ref.sample_many(ts)
    for i, t in enumerate(ts):
        one = ref.sample(t)
        for k in range(3):
            np.testing.assert_array_equal(one[k], many[k][i])
    a, b = ref.sample(1.0), ref.sample(2.0)
    assert not np.shares_memory(a.s, b.s)
    assert ref.sample(1).s.dtype == float  # an integer time is a time


@pytest.mark.parametrize("t", [0.0, 0.25, 0.5, 1.0, 2.5, 10.0])
def test_paper_simulation_reference_values(t):
    """yr1 = 0.6 sin(3.14 t)(1 - e^-t), yr2 = 0.8 sin(3.14 t)(1 - e^-t) [rad]."""
    ramp = 1.0 - math.exp(-t)
    expected = np.array([0.6, 0.8]) * math.sin(3.14 * t) * ramp
    np.testing.assert_allclose(REFERENCES["paper_simulation"].sample(t).s, expected, atol=1e-15)


def test_paper_simulation_reference_by_hand():
    """One value worked out by hand: t = 0.5 s."""
    s = REFERENCES["paper_simulation"].sample(0.5).s
    # sin(1.57) = 0.99999968, 1 - exp(-0.5) = 0.39346934
    assert s[0] == pytest.approx(0.6 * 0.99999968 * 0.39346934, rel=1e-7)
    assert s[1] == pytest.approx(0.8 * 0.99999968 * 0.39346934, rel=1e-7)


@pytest.mark.parametrize("t", [0.0, 0.3, 1.0, 4.0])
def test_paper_payload_reference_values(t):
    """10 [1 - cos(3.14 t)] [1 - e^-t], read in degrees."""
    expected = math.radians(10.0) * (1 - math.cos(3.14 * t)) * (1 - math.exp(-t))
    assert REFERENCES["paper_payload"].sample(t).s[0] == pytest.approx(expected, abs=1e-15)


@pytest.mark.parametrize("name", ["paper_simulation", "paper_payload"])
def test_paper_references_start_at_rest(name):
    s0 = REFERENCES[name].sample(0.0)
    np.testing.assert_allclose(s0.s, 0.0, atol=1e-15)
    np.testing.assert_allclose(s0.s_dot, 0.0, atol=1e-15)


def test_ramp_without_zero_start_has_initial_rate():
    """s(0) = 0 always, but s_dot(0) = p(0) / ramp_time when the sine part is not 0 at t = 0."""
    ref = RampedSine(amplitude=(1.0,), phase=(0.5,), ramp_time=0.4)
    np.testing.assert_allclose(ref.sample(0.0).s_dot, [math.sin(0.5) / 0.4], rtol=1e-14)


def test_nv_from_longest_tuple():
    assert RampedSine(amplitude=(1.0,), omega=(1.0, 2.0, 3.0)).nv == 3
    assert RampedSine(amplitude=(1.0,), nv=2).sample(1.0).s.shape == (2,)


def test_reference_range_brackets_samples():
    ref = REFERENCES["paper_simulation"]
    (s_lo, s_hi), (sd_lo, sd_hi) = reference_range(ref, 10.0)
    # late in the run the ramp is ~1: the range is ~ +-A and +-A w
    np.testing.assert_allclose(s_hi, [0.6, 0.8], rtol=1e-3)
    np.testing.assert_allclose(s_lo, [-0.6, -0.8], rtol=1e-3)
    assert np.all(sd_hi >= 0.99 * np.array([0.6, 0.8]) * 3.14)
    assert np.all(sd_lo <= -0.99 * np.array([0.6, 0.8]) * 3.14)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"amplitude": (np.nan,)},
        {"amplitude": (1.0,), "omega": (np.inf,)},
        {"amplitude": (1.0,), "ramp_time": 0.0},
        {"amplitude": (1.0,), "ramp_time": -1.0},
        {"amplitude": (1.0, 2.0), "omega": (1.0, 2.0, 3.0)},
        {"amplitude": ()},
    ],
)
def test_invalid_reference_raises(kwargs):
    with pytest.raises(ConfigError):
        RampedSine(**kwargs)
