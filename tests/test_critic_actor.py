"""dobac_pin.critic (Eqs. 11-16) and dobac_pin.actor (Eqs. 17, 22), alone."""

from __future__ import annotations

import numpy as np
import pytest

from dobac_pin.control.actor import Actor
from dobac_pin.control.critic import Critic
from dobac_pin.control.rbf import GaussianRbf, rbf_centers

GAMMA = 0.1


@pytest.fixture
def critic(rng):
    rbf = GaussianRbf(rbf_centers(10, 2, "random", seed=1), 1.0, np.zeros(2), np.full(2, 0.05))
    c = Critic(rbf, Q=[50.0, 200.0], R=[0.1, 0.1], gamma=GAMMA, kc1=2.0, kc2=0.1)
    c.Wc = rng.normal(size=10)
    return c


@pytest.fixture
def actor(rng):
    rbf = GaussianRbf(rbf_centers(10, 4, "random", seed=2), 1.0, np.zeros(4), np.ones(4))
    a = Actor(rbf, 2, ka1=20.0, ka2=1.0, ka3=5.0, K_V=[1e-3, 2e-3])
    a.Wa = rng.normal(size=(10, 2))
    return a


def sample_errors(rng):
    return rng.uniform(-0.05, 0.05, 2), rng.uniform(-0.5, 0.5, 2)


def test_cost_is_quadratic_form(critic):
    z1, u = np.array([0.01, -0.02]), np.array([3.0, -1.0])
    expected = z1 @ np.diag([50.0, 200.0]) @ z1 + u @ np.diag([0.1, 0.1]) @ u
    assert critic.cost(z1, u) == pytest.approx(expected, rel=1e-14)


def test_value_is_wc_phi(critic, rng):
    z1, z1_dot = sample_errors(rng)
    V, _ = critic.evaluate(z1, z1_dot)
    assert V == pytest.approx(critic.Wc @ critic.rbf(z1), rel=1e-14)


def test_K_is_gradient_of_td_error(critic, rng):
    """K = d e_c / d Wc, by central differences on td_error."""
    for _ in range(5):
        z1, z1_dot = sample_errors(rng)
        _, K = critic.evaluate(z1, z1_dot)
        r = float(rng.uniform(0.0, 10.0))
        W0, h = critic.Wc.copy(), 1e-6
        grad = np.empty_like(W0)
        for i in range(len(W0)):
            critic.Wc = W0.copy()
            critic.Wc[i] += h
            plus = critic.td_error(r, K)
            critic.Wc[i] -= 2 * h
            minus = critic.td_error(r, K)
            grad[i] = (plus - minus) / (2 * h)
        critic.Wc = W0
        np.testing.assert_allclose(grad, K, rtol=1e-6, atol=1e-9)


def test_td_error_is_r_plus_vdot_minus_gamma_v(critic, rng):
    """Wc^T K = V_hat' - gamma V_hat, with V_hat' by finite differences along z1(t)."""
    for _ in range(5):
        z1, z1_dot = sample_errors(rng)
        V, K = critic.evaluate(z1, z1_dot)
        h = 1e-6
        V_dot = (
            critic.Wc @ critic.rbf(z1 + h * z1_dot) - critic.Wc @ critic.rbf(z1 - h * z1_dot)
        ) / (2 * h)
        r = 3.7
        assert critic.td_error(r, K) == pytest.approx(r + V_dot - GAMMA * V, rel=1e-6, abs=1e-9)
        # the paper's printed sign (+gamma phi) would give a different value
        K_printed = K + 2 * GAMMA * critic.rbf(z1)
        assert abs(r + critic.Wc @ K_printed - (r + V_dot - GAMMA * V)) > 1e-3 * abs(V)


def test_critic_update_is_eq16(critic, rng):
    z1, z1_dot = sample_errors(rng)
    _, K = critic.evaluate(z1, z1_dot)
    r, dt, W0 = 2.0, 1e-4, critic.Wc.copy()
    e_c = critic.update(r, K, dt)
    assert e_c == pytest.approx(r + W0 @ K, rel=1e-14)
    np.testing.assert_allclose(critic.Wc, W0 + dt * (-2.0 * e_c * K - 0.1 * W0), rtol=1e-14)


def test_critic_update_descends_the_squared_td_error(critic, rng):
    """With kc2 = 0 the step is -dt kc1 grad(e_c^2 / 2): the loss drops, to first order."""
    critic.kc2 = 0.0
    for _ in range(5):
        z1, z1_dot = sample_errors(rng)
        _, K = critic.evaluate(z1, z1_dot)
        r = float(rng.uniform(0.0, 10.0))
        W0, dt = critic.Wc.copy(), 1e-5

        def loss(W, r=r, K=K):
            critic.Wc = W
            return 0.5 * critic.td_error(r, K) ** 2

        h = 1e-6
        grad = np.array([(loss(W0 + h * e) - loss(W0 - h * e)) / (2 * h) for e in np.eye(len(W0))])
        before = loss(W0.copy())
        critic.Wc = W0.copy()
        critic.update(r, K, dt)
        step = critic.Wc - W0
        np.testing.assert_allclose(step, -dt * critic.kc1 * grad, rtol=1e-5, atol=1e-12)
        after = loss(critic.Wc.copy())
        assert after < before
        assert before - after == pytest.approx(dt * critic.kc1 * grad @ grad, rel=1e-2)
        critic.Wc = W0


def test_critic_reset_zeros_weights(critic):
    critic.reset()
    np.testing.assert_array_equal(critic.Wc, np.zeros(10))


def test_actor_output_is_wa_transpose_phi(actor, rng):
    xa = rng.uniform(-1, 1, 4)
    phi = actor.features(xa)
    np.testing.assert_allclose(actor.output(phi), actor.Wa.T @ phi, rtol=1e-14)
    assert actor.output(phi).shape == (2,)


def test_actor_update_is_eq22(actor, rng):
    """Wa' = -ka1 phi (K_V V + Wa^T phi)^T - ka2 Wa - ka3 phi x2_tilde^T, term by term."""
    for _ in range(3):
        phi = actor.features(rng.uniform(-1, 1, 4))
        V = float(rng.uniform(-50, 50))
        x2_tilde = rng.normal(size=2) * 1e-2
        dt, Wa = 5e-4, actor.Wa.copy()
        ka1, ka2, ka3, K_V = 20.0, 1.0, 5.0, np.array([1e-3, 2e-3])
        Wa_dot = np.zeros_like(Wa)
        for i in range(Wa.shape[0]):
            for j in range(Wa.shape[1]):
                f_hat_j = sum(Wa[k, j] * phi[k] for k in range(Wa.shape[0]))
                Wa_dot[i, j] = (
                    -ka1 * phi[i] * (K_V[j] * V + f_hat_j)
                    - ka2 * Wa[i, j]
                    - ka3 * phi[i] * x2_tilde[j]
                )
        actor.update(phi, V, x2_tilde, dt)
        np.testing.assert_allclose(actor.Wa, Wa + dt * Wa_dot, rtol=1e-12, atol=1e-15)


def test_actor_critic_term_pulls_f_hat_to_minus_KV_V(actor, rng):
    """With ka2 = ka3 = 0, f_hat = Wa^T phi relaxes to -K_V V at a fixed input."""
    actor.ka2 = actor.ka3 = 0.0
    phi = actor.features(rng.uniform(-0.3, 0.3, 4))
    V = 40.0
    for _ in range(20000):
        actor.update(phi, V, np.zeros(2), 5e-4)
    np.testing.assert_allclose(actor.output(phi), -actor.K_V * V, rtol=1e-6)


def test_actor_reset_and_KV_broadcast(rng):
    rbf = GaussianRbf(rbf_centers(6, 2), 1.0, 0.0, 1.0)
    a = Actor(rbf, 1, 1.0, 1.0, 1.0, K_V=0.5)
    np.testing.assert_array_equal(a.K_V, [0.5])
    a.Wa = rng.normal(size=(6, 1))
    a.reset()
    np.testing.assert_array_equal(a.Wa, np.zeros((6, 1)))


# --- one critic per joint (DobacGains(critic_shape="per_joint")) --------------------------
# A plain-numpy reference of the tick with the paper's literal Wc = zeros(N, m): the
# compiled kernel is checked against it (the reference lives here, not in the package).


def _per_joint_reference_tick(ctl, Wa, Wc, h, x2_hat, q, v, ref):
    """One tick of Controller 1 with one critic per joint, in numpy: (u, f_hat, xi_hat)
    and the states advanced in place."""
    c, law, arm, dt = ctl.gains, ctl.law, ctl.arm, ctl.dt
    z1 = q - arm.q_home - ref.s
    z1_dot = v - ref.s_dot
    phi_a = ctl.actor.rbf(np.concatenate((q - arm.q_home, v)))
    f_hat = Wa.T @ phi_a
    a = c.observer_bandwidth
    xi_hat = h + a * v
    gu = ref.s_ddot - law.k1 * z1_dot - law.k2 * (z1_dot + law.k1 * z1) - f_hat - xi_hat
    M = arm.mass_matrix(q)
    u = M @ gu  # no saturation at these states
    phi_c, jac = ctl.critic.rbf.value_and_jacobian(z1)
    K = jac @ z1_dot - c.gamma * phi_c
    V = Wc.T @ phi_c
    Q, R, K_V = ctl.critic.Q, ctl.critic.R, ctl.actor.K_V
    x2_tilde = x2_hat - v
    pull = c.ka1 * (K_V * V + Wa.T @ phi_a) + c.ka3 * x2_tilde
    r = Q * z1 * z1 + R * u * u
    e_c = r + Wc.T @ K
    Wa += dt * (-np.outer(phi_a, pull) - c.ka2 * Wa)
    Wc += dt * (-c.kc1 * np.outer(K, e_c) - c.kc2 * Wc)
    x2_hat += dt * (gu + f_hat + xi_hat - c.beta * (x2_hat - v))
    h += dt * (-a * (h + a * v) - a * (f_hat + gu))
    return u, f_hat, xi_hat, float(V.sum())


def test_per_joint_critic_kernel_equals_its_numpy_reference():
    import dobac_pin as dp

    study = dp.paper_simulation()
    arm = study.load_arm()
    cfg = study.gains["controller1"].replace(critic_shape="per_joint", K_V=(1e-2,))
    ctl = dp.make_controller("controller1", arm, study.law, study.reference, 2.0, gains=cfg)
    rng = np.random.default_rng(3)
    q, v = np.array([0.3, -0.2]), np.array([0.4, 0.1])
    ctl.reset(0.0, q, v)
    assert ctl.critic.Wc.shape == (10, 2)
    Wa, Wc = np.zeros((10, 2)), np.zeros((10, 2))
    h, x2_hat = -cfg.observer_bandwidth * v, v.copy()
    for k in range(200):
        t = 0.5 + k * study.law.dt
        ref = study.reference.sample(t)
        q = arm.q_home + ref.s + 0.02 * rng.normal(size=2)  # near the reference: the
        v = ref.s_dot + 0.05 * rng.normal(size=2)  # critic's RBFs span 0.05 rad of z1
        u = ctl.compute(t, q, v, ref)
        u_ref, f_ref, xi_ref, value = _per_joint_reference_tick(ctl, Wa, Wc, h, x2_hat, q, v, ref)
        np.testing.assert_allclose(u, u_ref, rtol=1e-11, atol=1e-12)
        assert ctl.value == pytest.approx(value, rel=1e-9, abs=1e-15)
        np.testing.assert_allclose(ctl.f_hat, f_ref, rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(ctl.xi_hat, xi_ref, rtol=1e-11, atol=1e-12)
    np.testing.assert_allclose(ctl.critic.Wc, Wc, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(ctl.actor.Wa, Wa, rtol=1e-9, atol=1e-15)
    assert np.abs(Wc).max() > 1e-3 and np.abs(Wa).max() > 1e-4  # both learned
    assert not np.allclose(Wc[:, 0], Wc[:, 1])  # two critics, not one
