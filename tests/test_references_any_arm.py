"""References for n joints: minimum jerk, a user callable, CSV samples, and the generalised
sine kept inside the joint limits of arms the defaults were not tuned on."""

from __future__ import annotations

import functools
import warnings

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from dobac_pin import ConfigError, RampedSine
from dobac_pin.model import load_arm
from dobac_pin.reference import CallableReference, MinimumJerk, SampledReference
from dobac_pin.studies import (
    ReferenceLimitWarning,
    check_reference_limits,
    minjerk_for_arm,
    sine_for_arm,
)

H = 1e-5  # [s] central-difference step


def assert_derivatives(ref, times, atol_rate=1e-7, atol_acc=1e-6):
    """s_dot and s_ddot against central differences of s and s_dot."""
    for t in times:
        now, before, after = ref.sample(t), ref.sample(t - H), ref.sample(t + H)
        scale = max(1.0, np.abs(now.s_dot).max())
        fd = (after.s - before.s) / (2 * H)
        np.testing.assert_allclose(now.s_dot, fd, atol=atol_rate * scale)
        scale = max(1.0, np.abs(now.s_ddot).max())
        fd = (after.s_dot - before.s_dot) / (2 * H)
        np.testing.assert_allclose(now.s_ddot, fd, atol=atol_acc * scale)


# --- Minimum jerk --------------------------------------------------------------------------

WAYPOINTS = ((0.0, 0.0, 0.0), (0.5, -0.3, 1.0), (-0.2, 0.4, 0.0), (0.1, 0.1, -0.6))


@pytest.fixture(params=[True, False], ids=["cyclic", "one_pass"])
def minjerk(request) -> MinimumJerk:
    return MinimumJerk(WAYPOINTS, segment_time=1.5, cyclic=request.param)


def test_minjerk_derivatives_match_finite_differences(minjerk, rng):
    end = 1.5 * (len(WAYPOINTS) - (0 if minjerk.cyclic else 1))
    times = np.concatenate((rng.uniform(H, end - H, 30), [0.75, 1.5 + 0.1, 2.9]))
    assert_derivatives(minjerk, times)


def test_minjerk_passes_waypoints_at_rest(minjerk):
    assert minjerk.nv == 3
    for k, point in enumerate(WAYPOINTS):
        sample = minjerk.sample(1.5 * k)
        np.testing.assert_allclose(sample.s, point, atol=1e-12)
        np.testing.assert_allclose(sample.s_dot, 0.0, atol=1e-12)
        np.testing.assert_allclose(sample.s_ddot, 0.0, atol=1e-12)
        # ... and arrives there at rest from the previous segment.
        if k:
            before = minjerk.sample(1.5 * k - 1e-9)
            np.testing.assert_allclose(before.s, point, atol=1e-8)
            np.testing.assert_allclose(before.s_dot, 0.0, atol=1e-6)
            np.testing.assert_allclose(before.s_ddot, 0.0, atol=1e-5)


def test_minjerk_midpoint_is_halfway():
    ref = MinimumJerk(((0.0,), (2.0,)), segment_time=2.0, cyclic=False)
    mid = ref.sample(1.0)
    assert mid.s[0] == pytest.approx(1.0)
    assert mid.s_dot[0] == pytest.approx(1.875 * 2.0 / 2.0)  # peak speed 15/8 delta/T
    assert mid.s_ddot[0] == pytest.approx(0.0, abs=1e-12)


def test_minjerk_cyclic_wraps_to_the_start():
    ref = MinimumJerk(WAYPOINTS, segment_time=1.5, cyclic=True)
    period = 1.5 * len(WAYPOINTS)  # back to the first waypoint, then repeat
    np.testing.assert_allclose(ref.sample(period).s, WAYPOINTS[0], atol=1e-12)
    for t in (0.3, 1.7, 4.4, 5.9):
        for n in (1, 3):
            a, b = ref.sample(t), ref.sample(t + n * period)
            for x, y in zip(a, b, strict=True):
                np.testing.assert_allclose(y, x, atol=1e-9)
    # The closing segment goes from the last waypoint back to the first, smoothly.
    assert_derivatives(ref, [period - 0.2, period - H * 2, period + H * 2])


def test_minjerk_one_pass_holds_the_last_waypoint():
    ref = MinimumJerk(WAYPOINTS, segment_time=1.5, cyclic=False)
    for t in (4.5, 5.0, 100.0):
        sample = ref.sample(t)
        np.testing.assert_allclose(sample.s, WAYPOINTS[-1])
        np.testing.assert_allclose(sample.s_dot, 0.0)
        np.testing.assert_allclose(sample.s_ddot, 0.0)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"waypoints": ((0.0, 0.0),)},
        {"waypoints": ((0.0, 0.0), (1.0,))},
        {"waypoints": ((0.0,), (float("nan"),))},
        {"waypoints": ((0.0,), (float("inf"),))},
        {"waypoints": ((0.0,), (1.0,)), "segment_time": 0.0},
        {"waypoints": ((0.0,), (1.0,)), "segment_time": -1.0},
        {"waypoints": ((0.0,), (1.0,)), "segment_time": float("inf")},
    ],
    ids=["one_point", "ragged", "nan", "inf", "zero_time", "negative_time", "infinite_time"],
)
def test_minjerk_validation(kwargs):
    with pytest.raises(ConfigError):
        MinimumJerk(**kwargs)


# --- CSV samples ---------------------------------------------------------------------------

T_KNOTS = np.linspace(0.0, 2.0, 11)  # [s]


def knot_values(t):
    return np.column_stack((0.3 * np.sin(2.0 * t), 0.1 + 0.2 * t**2, -0.4 * np.cos(t)))


def write_csv(path, t, p, header="t, q1, q2, q3", comment="# joint angles [rad] of a demo"):
    lines = [comment, header] if header else [comment]
    lines += [", ".join(f"{x:.17g}" for x in (ti, *pi)) for ti, pi in zip(t, p, strict=True)]
    lines.insert(3, "")  # a blank line among the rows
    lines.append("   # a trailing comment")
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture
def csv_reference(tmp_path) -> SampledReference:
    path = write_csv(tmp_path / "demo.csv", T_KNOTS, knot_values(T_KNOTS))
    return SampledReference.from_csv(path)


def test_csv_reproduces_samples_at_knots(csv_reference):
    ref = csv_reference
    assert ref.nv == 3
    assert (ref.t0, ref.t1) == (0.0, 2.0)
    for t, p in zip(T_KNOTS, knot_values(T_KNOTS), strict=True):
        np.testing.assert_allclose(ref.sample(t).s, p, atol=1e-12)


def test_csv_offset_is_subtracted(tmp_path):
    offset = np.array([0.5, -1.0, 2.0])
    path = write_csv(tmp_path / "demo.csv", T_KNOTS, knot_values(T_KNOTS))
    ref = SampledReference.from_csv(path, offset=offset)
    for t, p in zip(T_KNOTS, knot_values(T_KNOTS), strict=True):
        np.testing.assert_allclose(ref.sample(t).s, p - offset, atol=1e-12)


def test_csv_derivatives_are_the_splines(csv_reference, rng):
    spline = CubicSpline(T_KNOTS, knot_values(T_KNOTS), bc_type="clamped")
    times = rng.uniform(0.01, 1.99, 25)
    for t in times:
        sample = csv_reference.sample(t)
        np.testing.assert_allclose(sample.s, spline(t), atol=1e-12)
        np.testing.assert_allclose(sample.s_dot, spline(t, 1), atol=1e-10)
        np.testing.assert_allclose(sample.s_ddot, spline(t, 2), atol=1e-9)
    assert_derivatives(csv_reference, times)
    # Clamped: the spline starts at rest.
    np.testing.assert_allclose(csv_reference.sample(0.0).s_dot, 0.0, atol=1e-12)


def test_csv_holds_after_the_end_and_before_the_start(csv_reference):
    last, first = knot_values(T_KNOTS)[-1], knot_values(T_KNOTS)[0]
    for t in (2.0, 2.5, 50.0):
        sample = csv_reference.sample(t)
        np.testing.assert_allclose(sample.s, last, atol=1e-12)
        np.testing.assert_allclose(sample.s_dot, 0.0)
        np.testing.assert_allclose(sample.s_ddot, 0.0)
    np.testing.assert_allclose(csv_reference.sample(-1.0).s, first, atol=1e-12)


def test_csv_without_header(tmp_path):
    path = write_csv(tmp_path / "bare.csv", T_KNOTS, knot_values(T_KNOTS), header="")
    ref = SampledReference.from_csv(path)
    np.testing.assert_allclose(ref.sample(1.0).s, knot_values(np.array([1.0]))[0], atol=1e-12)


def test_one_joint_samples():
    ref = SampledReference(np.array([0.0, 1.0, 2.0]), np.array([0.0, 1.0, 0.0]))
    assert ref.nv == 1
    assert ref.sample(1.0).s.shape == (1,)


BAD_CSVS = {
    "empty": "",
    "comments_only": "# nothing\n\n",
    "header_only": "t, q1\n",
    "two_headers": "t, q1\ntime, angle\n0, 0\n1, 1\n",
    "text_after_rows": "t, q1\n0, 0\n1, oops\n",
    "ragged": "0, 0, 0\n1, 1\n2, 2, 2\n",
    "time_only": "0\n1\n2\n",
    "one_row": "t, q1\n0, 0.5\n",
    "nan": "0, 0\n1, nan\n2, 0\n",
    "inf": "0, 0\n1, inf\n2, 0\n",
    "time_not_increasing": "0, 0\n1, 1\n1, 2\n",
    "time_decreasing": "0, 0\n2, 1\n1, 2\n",
}


@pytest.mark.parametrize("name", BAD_CSVS)
def test_bad_csv_raises(tmp_path, name):
    path = tmp_path / f"{name}.csv"
    path.write_text(BAD_CSVS[name])
    with pytest.raises(ConfigError):
        SampledReference.from_csv(path)


def test_missing_csv_raises(tmp_path):
    with pytest.raises(ConfigError, match="no such CSV file"):
        SampledReference.from_csv(tmp_path / "missing.csv")


def test_bad_row_is_located(tmp_path):
    path = tmp_path / "demo.csv"
    path.write_text("t, q1\n0, 0\n1, oops\n")
    with pytest.raises(ConfigError, match=r"demo\.csv:3"):
        SampledReference.from_csv(path)


# --- A user callable -----------------------------------------------------------------------


def test_callable_reference_passes_values_through():
    def circle(t):
        return (
            np.array([np.cos(t), np.sin(t)]),
            np.array([-np.sin(t), np.cos(t)]),
            np.array([-np.cos(t), -np.sin(t)]),
        )

    ref = CallableReference(circle, 2)
    assert ref.nv == 2
    sample = ref.sample(0.4)
    np.testing.assert_allclose(sample.s, [np.cos(0.4), np.sin(0.4)])
    assert all(x.dtype == float for x in sample)
    assert_derivatives(ref, [0.1, 1.0, 3.0])


def test_callable_reference_accepts_lists_and_scalars():
    ref = CallableReference(lambda t: [t, 1.0, 0.0], 1)
    sample = ref.sample(2.0)
    assert [x.shape for x in sample] == [(1,)] * 3
    assert sample.s[0] == 2.0


@pytest.mark.parametrize(
    "fn, nv",
    [
        (lambda t: np.zeros(2), 2),  # one array, not three
        (lambda t: (np.zeros(2), np.zeros(2)), 2),  # two arrays
        (lambda t: (np.zeros(3), np.zeros(3), np.zeros(3)), 2),  # wrong length
        (lambda t: (np.zeros(2), np.zeros(2), np.zeros(1)), 2),  # one of them wrong
        (lambda t: {"s": 0.0}, 1),  # not a sequence
    ],
    ids=["single", "pair", "wrong_length", "mixed_length", "dict"],
)
def test_callable_reference_validation(fn, nv):
    with pytest.raises(ConfigError):
        CallableReference(fn, nv)


# --- The generalised sine inside the joint limits ------------------------------------------

DURATION = 20.0  # [s]
ARMS = {
    "ur5": ("ur5", ()),
    "panda_fingers_locked": ("panda", ("panda_finger_joint1", "panda_finger_joint2")),
    # a prismatic finger with a 4 cm range (the second mimics it: locked, or refused)
    "panda": ("panda", ("panda_finger_joint2",)),
}


@functools.cache
def get_arm(key: str):
    name, lock = ARMS[key]
    return load_arm(name, lock=lock)


@pytest.fixture(params=list(ARMS))
def arm_key(request) -> str:
    return request.param


def visited_angles(arm, ref, duration=DURATION, n=4001):
    """Absolute joint coordinates of the reference configurations, from pin.integrate."""
    times = np.linspace(0.0, duration, n)
    return np.array([arm.angles(arm.configuration(ref.sample(t).s)) for t in times])


@pytest.mark.parametrize("make", [sine_for_arm, minjerk_for_arm], ids=["sine", "minjerk"])
def test_default_references_stay_inside_joint_limits(arm_key, make):
    arm = get_arm(arm_key)
    ref = make(arm)
    assert ref.nv == arm.nv
    angles = visited_angles(arm, ref)
    lo, hi = arm.position_limits()
    below, above = angles.min(0) < lo - 1e-9, angles.max(0) > hi + 1e-9
    bad = [arm.joint_names[j] for j in np.flatnonzero(below | above)]
    assert not bad, f"{make.__name__} leaves the joint limits on {bad}"
    with warnings.catch_warnings():
        warnings.simplefilter("error", ReferenceLimitWarning)
        assert check_reference_limits(arm, ref, DURATION) == []


def test_default_sine_moves_every_revolute_joint(arm_key):
    """Staying inside the limits must not be bought by standing still."""
    arm = get_arm(arm_key)
    angles = visited_angles(arm, sine_for_arm(arm))
    swing = angles.max(0) - angles.min(0)
    revolute = ~arm.prismatic_mask()
    assert np.all(swing[revolute] > 0.3)  # about 2 x 0.3 rad, less the ramp


def test_default_sine_joints_differ_in_frequency(arm_key):
    arm = get_arm(arm_key)
    ref = sine_for_arm(arm)
    omega = np.asarray(ref.omega)
    assert len(np.unique(omega)) == arm.nv


def test_large_amplitude_warns_for_the_joints_it_takes_outside(arm_key):
    arm = get_arm(arm_key)
    ref = RampedSine(amplitude=(3.5,), omega=(1.0,), nv=arm.nv)
    lo, hi = arm.position_limits()
    home = arm.angles(arm.q_home)
    expected = [
        name
        for j, name in enumerate(arm.joint_names)
        if home[j] - 3.4 < lo[j] or home[j] + 3.4 > hi[j]
    ]
    assert expected  # every test arm has a joint this swing breaks
    with pytest.warns(ReferenceLimitWarning) as record:
        messages = check_reference_limits(arm, ref, DURATION)
    assert len(messages) == len(record) == len(expected)
    for name, message in zip(expected, messages, strict=True):
        assert repr(name) in message and "outside its limits" in message


def test_ur5_elbow_is_the_only_joint_limited_to_pi():
    ur5 = load_arm("ur5")
    ref = RampedSine(amplitude=(3.5,), omega=(1.0,), nv=ur5.nv)
    with pytest.warns(ReferenceLimitWarning, match="elbow_joint"):
        messages = check_reference_limits(ur5, ref, DURATION)
    assert len(messages) == 1
