"""Continuous joints (nq = 2, nv = 1 per joint): a reference that crosses +-pi is tracked
with no jump in the error, while the measured angle wraps."""

from __future__ import annotations

import numpy as np
import pytest

import dobac_pin as dp
from dobac_pin.model import load_arm
from dobac_pin.studies import defaults_for

DURATION = 5.0  # [s]
WINDOW = DURATION / 2  # [s] the second half
# 4 rad swings: both joints pass +-pi (twice each) inside the run.
REFERENCE = dp.RampedSine(amplitude=(4.0, -4.0), omega=(0.4, 0.5), nv=2)


def wrap(x: np.ndarray) -> np.ndarray:
    return (x + np.pi) % (2 * np.pi) - np.pi


def measured_angles(q: np.ndarray) -> np.ndarray:
    """Joint angles in (-pi, pi] from the (cos, sin) pairs of q."""
    return np.arctan2(q[:, 1::2], q[:, 0::2])


@pytest.fixture(scope="module")
def arm() -> dp.Arm:
    return load_arm("double_pendulum_continuous")


def run(arm, controller: str) -> dp.SimulationResult:
    settings = defaults_for(arm)
    plant = dp.Plant(arm, settings.plant)
    ctrl = dp.make_controller(
        controller, arm, settings.law, REFERENCE, DURATION, plant=plant, gains=settings.gains
    )
    return dp.simulate(plant, ctrl, REFERENCE, DURATION)


@pytest.fixture(scope="module")
def dobac(arm) -> dp.SimulationResult:
    return run(arm, "dobac")


@pytest.fixture(scope="module")
def pd(arm) -> dp.SimulationResult:
    return run(arm, "pd")


def test_the_arm_has_continuous_joints(arm):
    assert (arm.nq, arm.nv) == (4, 2)
    lo, hi = arm.position_limits()
    assert np.all(np.isinf(lo)) and np.all(np.isinf(hi))


def test_the_reference_crosses_pi(arm):
    s = np.array([REFERENCE.sample(t).s for t in np.linspace(0.0, DURATION, 2001)])
    angles = arm.angles(arm.q_home) + s  # home is angle 0
    assert np.all(np.abs(angles).max(0) > np.pi + 0.3)
    # The reference configuration itself wraps: it is a (cos, sin) pair, not an angle.
    q_ref = np.array([arm.configuration(x) for x in s])
    np.testing.assert_allclose(np.hypot(q_ref[:, 0::2], q_ref[:, 1::2]), 1.0, atol=1e-12)
    jumps = np.abs(np.diff(measured_angles(q_ref), axis=0)).max(0)
    assert np.all(jumps > 6.0)


def test_no_nan(dobac):
    for name in ("q", "v", "tau", "z1", "lumped_hat"):
        assert np.all(np.isfinite(getattr(dobac, name))), name


def test_measured_angle_wraps(dobac):
    angles = measured_angles(dobac.q)
    assert np.all(np.abs(angles) <= np.pi + 1e-12)
    jumps = np.abs(np.diff(angles, axis=0)).max(0)
    assert np.all(jumps > 2 * np.pi - 0.1)  # each joint goes through +-pi
    unwrapped = np.unwrap(angles, axis=0)
    assert np.all(np.abs(unwrapped).max(0) > np.pi + 0.3)
    # The configuration stays on the unit circle (pin.integrate, not angle arithmetic).
    np.testing.assert_allclose(np.hypot(dobac.q[:, 0::2], dobac.q[:, 1::2]), 1.0, atol=1e-9)


def test_no_jump_in_the_error(dobac):
    de = np.abs(np.diff(dobac.z1, axis=0)).max()
    assert de < 1e-2  # vs the 2 pi a naive angle difference would show at the crossing
    assert np.abs(dobac.z1).max() < 0.5


def test_error_is_the_wrapped_angle_difference(dobac):
    """e (pin.difference) equals the measured minus the reference angle, wrapped."""
    expected = wrap(measured_angles(dobac.q) - measured_angles(dobac.q_ref))
    np.testing.assert_allclose(dobac.z1, expected, atol=1e-9)


def test_error_is_small_at_the_crossings(dobac):
    angles = measured_angles(dobac.q)
    crossing = np.abs(np.diff(angles, axis=0)) > np.pi  # tick k -> k + 1 wraps
    for j in range(2):
        ticks = np.flatnonzero(crossing[:, j])
        assert len(ticks) >= 1
        assert np.abs(dobac.z1[ticks, j]).max() < 0.05


def test_dobac_tracks_in_the_second_half(dobac):
    mz = dp.tracking_indices(dobac, WINDOW)["Mz"]
    assert np.all(mz < 0.05), mz


def test_dobac_beats_pd(dobac, pd):
    mz_dobac = dp.tracking_indices(dobac, WINDOW)["Mz"]
    mz_pd = dp.tracking_indices(pd, WINDOW)["Mz"]
    assert np.all(mz_dobac <= 0.5 * mz_pd), (mz_dobac, mz_pd)
    # pd's error crosses +-pi without a jump too.
    assert np.abs(np.diff(pd.z1, axis=0)).max() < 1e-2


def test_home_near_pi(arm):
    """A home configuration at 3 rad: a small swing about it crosses +-pi at once."""
    home = np.array([np.cos(3.0), np.sin(3.0), 1.0, 0.0])
    near_pi = load_arm("double_pendulum_continuous", q_home=home)
    ref = dp.RampedSine(amplitude=(0.5, 0.2), omega=(2.0,), nv=2)
    duration = 1.5
    settings = defaults_for(near_pi)
    plant = dp.Plant(near_pi, settings.plant)
    ctrl = dp.make_controller(
        "dobac", near_pi, settings.law, ref, duration, plant=plant, gains=settings.gains
    )
    result = dp.simulate(plant, ctrl, ref, duration)
    angles = measured_angles(result.q)
    assert np.abs(np.diff(angles[:, 0])).max() > 6.0  # joint 1 wraps
    assert np.abs(np.diff(result.z1, axis=0)).max() < 1e-2
    assert np.abs(result.z1).max() < 0.2
