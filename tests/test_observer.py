"""dobac_pin.observer and dobac_pin.estimator, alone, on the known system v' = g u + d.

The observer (Eq. 7) obeys xi_hat' = a (f + d - f_hat - xi_hat): a first-order filter of
bandwidth a. The estimator (Eq. 20) obeys x2_tilde' = -beta x2_tilde + (lumped_hat - truth).
Here v is integrated exactly between ticks (u held, the integral of d in closed form).
"""

from __future__ import annotations

import numpy as np
import pytest

from dobac_pin.control.estimator import SerialParallelEstimator
from dobac_pin.control.observer import DisturbanceObserver

G = np.linalg.inv(np.array([[3.84, 0.38], [0.38, 0.196]]))  # a 2-DOF arm's M^-1
V0 = np.array([0.3, -0.2])  # [rad/s]


def u_of(t: float) -> np.ndarray:
    """An arbitrary torque [N m]; the observer must not care."""
    return np.array([2.0 * np.sin(5.0 * t) + 1.0, np.cos(3.0 * t)])


def run_observer(a, d_integral, duration, dt, f_hat=None):
    """Feed the observer for ``duration`` s; return times and xi_hat at every tick.

    ``d_integral(t0, t1)`` is the exact integral of the unknown acceleration over [t0, t1].
    """
    f_hat = np.zeros(2) if f_hat is None else f_hat
    obs = DisturbanceObserver(a, 2)
    v = V0.copy()
    obs.reset(v)
    n = int(round(duration / dt))
    ts, xis = np.arange(n + 1) * dt, np.empty((n + 1, 2))
    for k in range(n):
        t = k * dt
        xis[k] = obs.estimate(v)
        gu = G @ u_of(t)
        obs.update(v, f_hat, gu, dt)
        v = v + dt * gu + d_integral(t, t + dt)
    xis[n] = obs.estimate(v)
    return ts, xis


def test_reset_starts_at_zero():
    obs = DisturbanceObserver(20.0, 2)
    obs.reset(V0)
    np.testing.assert_allclose(obs.estimate(V0), 0.0, atol=1e-15)


@pytest.mark.parametrize("a", [10.0, 20.0, 50.0])
def test_step_disturbance_converges_at_rate_a(a):
    D = np.array([1.5, -4.0])  # [rad/s^2]
    ts, xis = run_observer(a, lambda t0, t1: D * (t1 - t0), duration=4.0 / a, dt=1e-5 * 20 / a)
    err = np.linalg.norm(xis - D, axis=1)
    assert np.all(np.diff(err) < 0)  # the error decreases at every tick
    for frac in (0.25, 0.5, 1.0):
        k = int(round(frac * (len(ts) - 1)))
        ratio = err[k] / err[0]
        assert ratio == pytest.approx(np.exp(-a * ts[k]), rel=0.03)


def test_rate_error_shrinks_with_dt():
    """The gap to exp(-a t) is the Euler error of the update: it halves when dt halves."""
    a, D = 20.0, np.array([1.0, 1.0])
    gaps = []
    for dt in (4e-4, 2e-4, 1e-4):
        ts, xis = run_observer(a, lambda t0, t1: D * (t1 - t0), duration=0.1, dt=dt)
        gaps.append(abs(np.linalg.norm(xis[-1] - D) / np.linalg.norm(D) - np.exp(-a * ts[-1])))
    assert gaps[0] > gaps[1] > gaps[2]
    assert gaps[0] / gaps[1] == pytest.approx(2.0, rel=0.1)
    assert gaps[1] / gaps[2] == pytest.approx(2.0, rel=0.1)


def test_estimates_what_the_actor_has_not_learned():
    """With f_hat given, xi_hat converges to (f + d) - f_hat."""
    L, f_hat = np.array([2.0, -1.0]), np.array([0.5, 0.5])
    ts, xis = run_observer(20.0, lambda t0, t1: L * (t1 - t0), 1.0, 1e-4, f_hat=f_hat)
    np.testing.assert_allclose(xis[-1], L - f_hat, atol=1e-6)


def test_slowly_varying_disturbance_is_filtered_at_bandwidth_a():
    """d = D sin(w t): xi_hat follows the first-order filter's exact response, xi_hat(0) = 0."""
    a, w, D = 20.0, 1.0, np.array([3.0, -0.2])

    def d_integral(t0, t1):
        return D * (np.cos(w * t0) - np.cos(w * t1)) / w

    ts, xis = run_observer(a, d_integral, duration=3.0, dt=1e-4)
    t = ts[:, None]
    expected = (
        D / (a**2 + w**2) * (a**2 * np.sin(w * t) - a * w * np.cos(w * t) + a * w * np.exp(-a * t))
    )
    np.testing.assert_allclose(xis, expected, rtol=0, atol=2e-3 * np.abs(D).max())
    # after the transient the estimate lags d by about w / a of its amplitude
    late = ts > 1.0
    gap = np.abs(xis[late] - D * np.sin(w * ts[late, None])).max(axis=0)
    np.testing.assert_allclose(gap, np.abs(D) * w / a, rtol=0.05)


def run_estimator(beta, truth, lumped_hat, duration, dt):
    """x2_tilde at every tick for v' = g u + truth(t), the estimator given lumped_hat(t)."""
    est = SerialParallelEstimator(beta, 2)
    v = V0.copy()
    est.reset(v)
    n = int(round(duration / dt))
    ts, tilde = np.arange(n) * dt, np.empty((n, 2))
    for k in range(n):
        t = k * dt
        tilde[k] = est.error(v)
        gu = G @ u_of(t)
        est.update(v, gu, lumped_hat(t), dt)
        v = v + dt * (gu + truth(t))
    return ts, tilde


def test_estimator_reset_has_zero_error():
    est = SerialParallelEstimator(100.0, 2)
    est.reset(V0)
    np.testing.assert_array_equal(est.error(V0), 0.0)


@pytest.mark.parametrize("beta", [50.0, 100.0])
def test_estimator_steady_state_is_mismatch_over_beta(beta):
    truth, lumped_hat = np.array([2.0, -3.0]), np.array([2.5, -1.0])
    ts, tilde = run_estimator(beta, lambda t: truth, lambda t: lumped_hat, 0.3, 1e-4)
    np.testing.assert_allclose(tilde[-1], (lumped_hat - truth) / beta, rtol=1e-6)
    # and it got there at rate beta
    k = int(round(1.0 / beta / 1e-4))
    np.testing.assert_allclose(
        tilde[k], (lumped_hat - truth) / beta * (1 - np.exp(-1.0)), rtol=0.02
    )


def test_estimator_tracks_a_slow_mismatch():
    beta, w = 100.0, 1.0
    mismatch = np.array([1.0, -0.5])

    def truth(t):
        return np.array([3.0, 0.2]) * np.sin(t)

    def lumped_hat(t):
        return truth(t) + mismatch * np.cos(w * t)

    ts, tilde = run_estimator(beta, truth, lumped_hat, 2.0, 1e-4)
    late = ts > 0.5
    expected = mismatch * np.cos(w * ts[late, None]) / beta
    tol = 0.02 * np.abs(mismatch).max() / beta
    np.testing.assert_allclose(tilde[late], expected, rtol=0, atol=tol)
