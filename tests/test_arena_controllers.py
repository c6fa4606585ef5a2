"""The arena's controllers (ctc, mob, adrc, dob, dobac_model): their laws and estimates
against physics and analytic responses, their identities with the existing controllers,
and their runs on every kind of tick (fused, stepper, batch, a user's own loop)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

import dobac_pin as dp
from dobac_pin.control import CONTROLLERS, REGISTRY, actor_normalisation
from dobac_pin.model import load_arm
from dobac_pin.sim.batch import simulate_batch
from dobac_pin.sim.loop import simulate
from dobac_pin.studies import defaults_for

NEW = ("ctc", "mob", "adrc", "dob", "dobac_model")
ROBOTS = ("two_link_planar", "ur5")
EXACT = dp.PlantConfig()  # the plant is the nominal arm: no friction, disturbance, payload
FIELDS = (
    "q",
    "v",
    "tau",
    "z1",
    "lumped_true",
    "lumped_hat",
    "f_hat",
    "xi_hat",
    "value",
    "wa_norm",
    "wc_norm",
)


def setting(robot: str, dt: float | None = None, limits: bool = True):
    """(arm, spec, reference): the paper's Sec. 4.1 study on its arm, the defaults on
    any other; ``dt`` changes the control period, ``limits`` False the torque limits off."""
    arm = load_arm(robot)
    if robot == "two_link_planar":
        spec = dp.paper_simulation()
        reference = spec.reference
    else:
        spec = defaults_for(arm)
        reference = spec.build_reference(arm)
    law = spec.law if dt is None else spec.law.replace(dt=dt)
    return arm, spec.replace(law=law.replace(torque_limits=limits and law.torque_limits)), reference


def make(name, arm, spec, reference, duration, plant=None, gains=None):
    """Controller ``name`` of ``spec`` (its law and its gains, or ``gains``)."""
    gains = spec.gains if gains is None else gains
    return dp.make_controller(name, arm, spec.law, reference, duration, plant=plant, gains=gains)


def closed_loop(name, robot, plant_config, duration, dt=None, gains=None, **kwargs):
    arm, spec, reference = setting(robot, dt)
    plant = dp.Plant(arm, plant_config)
    ctl = make(name, arm, spec, reference, duration, plant=plant, gains=gains)
    return ctl, simulate(plant, ctl, reference, duration, **kwargs)


def nominal_bias(arm, q, v) -> np.ndarray:
    """h(q, v) = C v + G of the nominal arm, for every row of a log."""
    return np.array(
        [pin.nonLinearEffects(arm.model, arm.data, qk, vk) for qk, vk in zip(q, v, strict=True)]
    )


def minv_bias(arm, q, v) -> np.ndarray:
    """M^-1 h of the nominal arm for every row of a log [rad/s^2]."""
    h = nominal_bias(arm, q, v)
    return np.array([np.linalg.solve(arm.mass_matrix(qk), hk) for qk, hk in zip(q, h, strict=True)])


# --- The registry ----------------------------------------------------------------------
def test_the_registry_lists_the_arena_with_dobac_model_next_to_dobac():
    assert set(NEW) <= set(CONTROLLERS)
    assert CONTROLLERS.index("dobac_model") == CONTROLLERS.index("controller1") + 1
    for name in NEW:
        entry = REGISTRY[name]
        assert entry.summary and "\n" not in entry.summary and len(entry.summary) < 80
        assert dp.canonical_name(name) == name
        assert entry.arena and entry.learns == (name == "dobac_model")


def test_model_aware_dobac_needs_the_observer():
    arm, spec, reference = setting("two_link_planar")
    gains = spec.gains["controller1"]
    offset, scale = actor_normalisation(gains, reference, 1.0)
    with pytest.raises(dp.ConfigError, match="needs the observer"):
        dp.DobacController(arm, spec.law, gains, offset, scale, observer=False, feedforward=True)


# --- ctc -------------------------------------------------------------------------------
@pytest.mark.parametrize("robot", ROBOTS)
def test_ctc_tracks_an_exact_model_to_a_micro_radian(robot):
    """On a plant that is its nominal model, computed torque leaves only the zero-order
    hold's error, first order in dt (the torque is held over a period while the reference
    and the state move): at dt = 2e-5 s it is under 1e-6 rad (at the default 5e-4 s,
    1.5e-5 rad: the next test), where pd, without h, is off by over 1e-4 rad."""
    _, r = closed_loop("ctc", robot, EXACT, 1.0, dt=2e-5)
    assert np.abs(r.z1).max() < 1e-6
    _, rpd = closed_loop("pd", robot, EXACT, 1.0, dt=2e-5)
    assert np.abs(rpd.z1).max() > 1e-4


@pytest.mark.parametrize("robot", ROBOTS)
def test_ctc_on_an_exact_model_is_the_oracle_and_its_error_is_the_hold(robot):
    """With the nominal model exact, ctc's estimate -M^-1 h is the truth: the run is the
    oracle's, its estimate is the logged truth, and its error halves with dt."""
    _, r = closed_loop("ctc", robot, EXACT, 1.0)
    _, ro = closed_loop("oracle", robot, EXACT, 1.0)
    np.testing.assert_allclose(r.z1, ro.z1, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.lumped_hat, r.lumped_true, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(r.f_hat, 0.0)
    _, half = closed_loop("ctc", robot, EXACT, 1.0, dt=2.5e-4)
    assert np.abs(r.z1).max() / np.abs(half.z1).max() == pytest.approx(2.0, rel=0.05)


def test_ctc_is_pd_plus_the_nominal_h(rng):
    """u_ctc = u_pd + h(q, v) at any state (saturation off: the state is far off)."""
    arm, spec, reference = setting("ur5", limits=False)
    ctc = make("ctc", arm, spec, reference, 1.0)
    pd = make("pd", arm, spec, reference, 1.0)
    for _ in range(3):
        q, v = rng.uniform(-1.5, 1.5, arm.nv), rng.normal(size=arm.nv)
        t = float(rng.uniform(0.0, 1.0))
        for c in (ctc, pd):
            c.reset(t, q, v)
        u_ctc, u_pd = (c.compute(t, q, v, reference.sample(t)) for c in (ctc, pd))
        h = pin.nonLinearEffects(arm.model, arm.data, q, v)
        np.testing.assert_allclose(u_ctc, u_pd + h, rtol=0, atol=1e-12 * np.abs(u_ctc).max())
        np.testing.assert_allclose(ctc.xi_hat, -np.linalg.solve(arm.mass_matrix(q), h), rtol=1e-12)


# --- mob -------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "robot, offset", [("two_link_planar", (2.0, 0.5)), ("ur5", (8.0, 6.0, 4.0, 1.0, 1.0, 0.5))]
)
def test_the_momentum_residual_converges_to_a_constant_torque_at_rate_k_o(robot, offset):
    """A constant disturbance tau_d on the plant is the external torque tau_ext = -tau_d;
    the residual r = M xi_hat + h (from the log) follows tau_ext (1 - exp(-K_O t)) with
    K_O = a = 20 /s, to within Euler's a dt = 1 % (a rate 10 % off misses by 3 %)."""
    disturbance = dp.SinusoidalDisturbance(amplitude=(0.0,), offset=offset)
    gains = {"mob": dp.MobGains(momentum_observer_gain=20.0)}
    ctl, r = closed_loop("mob", robot, dp.PlantConfig(disturbance=disturbance), 0.3, gains=gains)
    arm, a = ctl.arm, ctl.gains.momentum_observer_gain
    M = np.array([arm.mass_matrix(q) for q in r.q])
    residual = np.einsum("kij,kj->ki", M, r.xi_hat) + nominal_bias(arm, r.q, r.v)
    np.testing.assert_allclose(residual[-1], ctl.residual, rtol=0, atol=1e-12)
    tau_ext = -np.asarray(offset)
    np.testing.assert_allclose(residual[0], 0.0, atol=1e-12)  # r(0) = 0
    ticks = [int(round(t / r.dt)) for t in (0.025, 0.05, 0.1, 0.2)]  # a t = 0.5 .. 4

    def worst(rate):  # the largest error at those times, relative to tau_ext
        expected = tau_ext * (1.0 - np.exp(-rate * r.t[ticks, None]))
        return (np.abs(residual[ticks] - expected) / np.abs(tau_ext)).max()

    assert worst(a) < a * r.dt
    assert min(worst(1.1 * a), worst(0.9 * a)) > 2 * a * r.dt


def test_mob_tick_by_hand(rng):
    """Two ticks: p_int += (M - M_prev) v, r = K_O (M v - p_int), xi_hat = M^-1 (r - C v - G),
    then p_int += dt (tau - C v - G + r)."""
    arm, spec, reference = setting("ur5", limits=False)
    ctl = make("mob", arm, spec, reference, 1.0)
    m, d, k_o, dt = arm.model, arm.data, ctl.gains.momentum_observer_gain, spec.law.dt
    q, v = rng.uniform(-1.5, 1.5, arm.nv), rng.normal(size=arm.nv)
    ctl.reset(0.0, q, v)
    M_prev = arm.mass_matrix(q)
    np.testing.assert_allclose(ctl.own_state("p_int"), M_prev @ v, rtol=1e-12, atol=1e-12)
    p_int = rng.normal(size=arm.nv)
    ctl.own_state("p_int")[:] = p_int
    for t in (0.4, 0.4 + dt):
        M = arm.mass_matrix(q)
        h = pin.computeCoriolisMatrix(m, d, q, v) @ v + pin.computeGeneralizedGravity(m, d, q)
        u = ctl.compute(t, q, v, reference.sample(t))
        p_int = p_int + (M - M_prev) @ v
        r = k_o * (M @ v - p_int)
        np.testing.assert_allclose(ctl.residual, r, rtol=1e-12, atol=1e-10)
        xi_hat = np.linalg.solve(M, r - h)
        np.testing.assert_allclose(ctl.xi_hat, xi_hat, rtol=1e-10, atol=1e-10)
        np.testing.assert_array_equal(ctl.f_hat, 0.0)
        p_int = p_int + dt * (u - h + r)
        np.testing.assert_allclose(ctl.own_state("p_int"), p_int, rtol=1e-12, atol=1e-10)
        M_prev = M
        q, v = q + dt * v + rng.normal(scale=1e-3, size=arm.nv), v + rng.normal(size=arm.nv)


def test_mob_follows_the_coriolis_matrix_form_to_first_order_in_dt():
    """The discrete observer (M differenced) against the continuous form it discretises,
    p_int += dt (tau + C^T v - G + r) with C = pin.computeCoriolisMatrix, replayed on the
    same run of UR5 under a disturbance of constant offsets and a sinusoid: the residuals
    agree to 1e-4 of the largest at dt = 1 ms (7e-5 measured), halving dt halves their
    difference (first order), and both follow the true external torque to 1 % once past
    their lag (0.5 % measured)."""
    disturbance = dp.SinusoidalDisturbance(amplitude=(3.0,), offset=(6.0, 4.0, 2.0, 1.0, 1.0, 0.5))
    config = dp.PlantConfig(disturbance=disturbance)
    gaps = []
    for dt in (1e-3, 5e-4):
        ctl, r = closed_loop("mob", "ur5", config, 0.5, dt=dt)
        arm, k_o = ctl.arm, ctl.gains.momentum_observer_gain
        m, d = arm.model, arm.data
        M = np.array([arm.mass_matrix(q) for q in r.q])
        residual = np.einsum("kij,kj->ki", M, r.xi_hat) + nominal_bias(arm, r.q, r.v)
        old = np.empty_like(residual)
        p_int = M[0] @ r.v[0]
        for k, (q, v, tau) in enumerate(zip(r.q, r.v, r.tau, strict=True)):
            old[k] = k_o * (M[k] @ v - p_int)
            C, G = pin.computeCoriolisMatrix(m, d, q, v), pin.computeGeneralizedGravity(m, d, q)
            p_int = p_int + dt * (tau + C.T @ v - G + old[k])
        scale = np.abs(old).max()
        gaps.append(np.abs(residual - old).max() / scale)
        # the true external torque M v' + h - tau = M (v' - M^-1 tau) + h, from the log
        tau_ext = np.einsum("kij,kj->ki", M, r.lumped_true) + nominal_bias(arm, r.q, r.v)
        settled = r.t > 10.0 / k_o
        for estimate in (residual, old):
            lag = np.abs(estimate[settled] - tau_ext[settled]).max() / np.abs(tau_ext).max()
            assert lag < 0.01
    assert gaps[0] < 1e-4
    assert 1.6 < gaps[0] / gaps[1] < 2.4


# --- adrc ------------------------------------------------------------------------------
def test_the_eso_converges_at_its_bandwidth():
    """Fed a plant that is exactly z1'' = (g u - s'') + d with d constant (integrated
    exactly over each period), the ESO's zhat3 follows the triple-pole response
    d (1 - (1 + w t + (w t)^2 / 2) exp(-w t)), w = 20 /s, to within Euler's w dt = 1 % of
    d (a bandwidth 10 % off misses by 6 %)."""
    arm, spec, reference = setting("two_link_planar", limits=False)
    ctl = make("adrc", arm, spec, reference, 1.0, gains=dp.AdrcGains(bandwidth=20.0))
    d, M = np.array([3.0, -1.5]), np.eye(2)  # [rad/s^2]; M = I: g u = u
    q, v = np.zeros(2), np.zeros(2)
    dt, w, n = spec.law.dt, ctl.gains.bandwidth, 800
    t = np.arange(n) * dt
    z3 = np.empty((n, 2))
    ctl.reset(0.0, q, v)
    for k in range(n):
        ref = reference.sample(t[k])
        ctl.kernel(ctl.P, ctl.X, q, v, ref.s, ref.s_dot, ref.s_ddot, M)
        if k == 0:  # started on the measured errors
            np.testing.assert_array_equal(ctl.z_hat[:2], [q - ref.s, v - ref.s_dot])
        z3[k] = ctl.xi_hat
        acc = ctl.out[:2] + d
        q, v = q + dt * v + 0.5 * dt * dt * acc, v + dt * acc

    def worst(rate):  # the largest error over the run, relative to d
        x = rate * t[:, None]
        expected = d * (1.0 - (1.0 + x + x * x / 2.0) * np.exp(-x))
        return (np.abs(z3 - expected) / np.abs(d)).max()

    assert worst(w) < w * dt
    assert min(worst(1.1 * w), worst(0.9 * w)) > 2 * w * dt


def test_adrc_estimates_the_lumped_term_and_keeps_the_measured_feedback():
    """In closed loop on the paper's plant, zhat3 follows f + d; the law's feedback is the
    measured one: g u = w - zhat3, f_hat = 0."""
    ctl, r = closed_loop("adrc", "two_link_planar", dp.paper_simulation().plant, 2.0)
    # 0.3 and 0.5: a triple pole at -a lags a sinusoid more than one pole does (docs)
    assert np.all(dp.estimate_rel_rms(r, 1.0) < 0.6)
    np.testing.assert_array_equal(r.f_hat, 0.0)
    arm, spec, reference = setting("two_link_planar")
    twin = make("pd", arm, spec, reference, 2.0)
    k = r.n // 2
    twin.reset(0.0, r.q[k], r.v[k])
    u_pd = twin.compute(r.t[k], r.q[k], r.v[k], reference.sample(r.t[k]))
    np.testing.assert_allclose(r.tau[k], u_pd - arm.mass_matrix(r.q[k]) @ r.xi_hat[k], rtol=1e-10)


# --- dob and dobac_model ---------------------------------------------------------------
@pytest.mark.parametrize("robot", ROBOTS)
def test_dob_is_controller1_with_a_frozen_actor(robot):
    """Controller 1 with ka1 = ka2 = ka3 = 0 (zero initial weights) keeps f_hat = 0, and
    then its torque, observer and trajectory are dob's (at the same observer gain) to the
    last bit."""
    arm, spec, reference = setting(robot)
    frozen = spec.gains_for("controller1", arm).replace(ka1=0.0, ka2=0.0, ka3=0.0)
    dob = dp.DobGains(observer_bandwidth=frozen.observer_bandwidth)
    plant_config = (
        dp.paper_simulation().plant if robot == "two_link_planar" else (defaults_for(arm).plant)
    )
    _, r1 = closed_loop("controller1", robot, plant_config, 1.0, gains=frozen)
    _, rd = closed_loop("dob", robot, plant_config, 1.0, gains=dob)
    np.testing.assert_array_equal(r1.f_hat, 0.0)
    for field in ("q", "v", "tau", "z1", "xi_hat", "lumped_hat", "lumped_true"):
        np.testing.assert_array_equal(getattr(rd, field), getattr(r1, field), err_msg=field)
    _, rc1 = closed_loop("controller1", robot, plant_config, 1.0)  # the actor does move it
    assert np.abs(rc1.tau - rd.tau).max() > 0


@pytest.mark.parametrize("robot", ROBOTS)
def test_dobac_model_on_an_exact_model_leaves_its_observer_near_zero(robot):
    """With the nominal model exact and nothing unknown, what the URDF does not know is
    zero: the observer and the actor together (f_hat + xi_obs, xi_obs = xi_hat + M^-1 h)
    stay within 1 % of the feed-forward M^-1 h, where Controller 1's observer carries all
    of it; and it tracks better than Controller 1."""
    ctl, r = closed_loop("dobac_model", robot, EXACT, 2.0)
    minvh = minv_bias(ctl.arm, r.q, r.v)
    xi_obs = r.xi_hat + minvh
    scale = np.abs(minvh).max()
    assert np.abs(r.f_hat + xi_obs).max() < 1e-2 * scale
    assert np.abs(xi_obs).max() < 5e-2 * scale
    _, r1 = closed_loop("controller1", robot, EXACT, 2.0)
    assert np.abs(r1.xi_hat).max() > 0.5 * scale
    assert np.abs(r.z1).max() < 0.1 * np.abs(r1.z1).max()


def test_dobac_model_tick_by_hand(rng):
    """u = M (w - f_hat - xi_obs) + h; xi_hat = xi_obs - M^-1 h; the observer's Eq. (7)
    takes g u - M^-1 h, the estimator's Eq. (20) g u + f_hat + xi_hat."""
    arm, spec, reference = setting("two_link_planar", limits=False)
    ctl = make("dobac_model", arm, spec, reference, 5.0)
    ctl.reset(0.0, np.zeros(2), np.zeros(2))
    ctl.actor.Wa = rng.normal(size=ctl.actor.Wa.shape)
    ctl.observer.h = rng.normal(size=2)
    ctl.estimator.x2_hat = rng.normal(size=2)
    h0, x2_hat0 = ctl.observer.h.copy(), ctl.estimator.x2_hat.copy()
    t, q, v = 1.3, np.array([0.45, -0.3]), np.array([0.8, -1.1])
    ref = reference.sample(t)
    u = ctl.compute(t, q, v, ref)
    c, law, M = ctl.gains, spec.law, arm.mass_matrix(q)
    h = pin.nonLinearEffects(arm.model, arm.data, q, v)
    z1, z1_dot = q - ref.s, v - ref.s_dot
    w = ref.s_ddot - law.k1 * z1_dot - law.k2 * (z1_dot + law.k1 * z1)
    a = c.observer_bandwidth
    f_hat, xi_obs = ctl.f_hat, h0 + a * v
    np.testing.assert_allclose(u, M @ (w - f_hat - xi_obs) + h, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(ctl.xi_hat, xi_obs - np.linalg.solve(M, h), rtol=1e-12)
    gu, minv_h = np.linalg.solve(M, u), np.linalg.solve(M, h)
    h_dot = -a * (h0 + a * v) - a * (f_hat + gu - minv_h)
    np.testing.assert_allclose(ctl.observer.h, h0 + law.dt * h_dot, rtol=1e-10)
    x2_dot = gu + f_hat + ctl.xi_hat - c.beta * (x2_hat0 - v)
    np.testing.assert_allclose(ctl.estimator.x2_hat, x2_hat0 + law.dt * x2_dot, rtol=1e-10)


# --- Continuous joints ----------------------------------------------------------------
@pytest.mark.parametrize("name", NEW)
def test_continuous_joints_cross_pi_without_a_jump(name):
    """On an arm of continuous joints whose reference crosses +-pi, the error (and the
    ESO, which runs on it) stays continuous while the measured angle wraps; every new
    controller tracks better than pd there."""
    arm = load_arm("double_pendulum_continuous")
    settings = defaults_for(arm)
    reference = dp.RampedSine(amplitude=(4.0, -4.0), omega=(0.4, 0.5), nv=2)
    runs = {}
    for controller in (name, "pd"):
        plant = dp.Plant(arm, settings.plant)
        ctl = dp.make_controller(
            controller, arm, settings.law, reference, 5.0, plant=plant, gains=settings.gains
        )
        runs[controller] = simulate(plant, ctl, reference, 5.0)
    r = runs[name]
    assert np.abs(r.s_ref).max() > np.pi  # the wrap happens inside the run
    assert np.abs(np.diff(r.z1, axis=0)).max() < 1e-3  # [rad] per tick: no 2 pi jump
    assert np.abs(r.z1).max() < np.abs(runs["pd"].z1).max()


# --- Every tick: fused, stepper, batch, compute() --------------------------------------
@pytest.mark.parametrize("name", NEW)
@pytest.mark.parametrize("robot", ROBOTS)
def test_fused_and_stepper_ticks_give_the_same_numbers(name, robot):
    arm = load_arm(robot)
    plant_config = defaults_for(arm).plant
    runs = [closed_loop(name, robot, plant_config, 0.5, fused=fused)[1] for fused in (True, False)]
    for field in FIELDS + ("saturated",):
        np.testing.assert_array_equal(getattr(runs[0], field), getattr(runs[1], field), field)
    assert np.abs(runs[0].lumped_hat).max() > 0


@pytest.mark.parametrize("name", NEW)
def test_a_batch_equals_its_single_runs(name):
    arm, spec, reference = setting("ur5")
    base = defaults_for(arm).plant
    plants = [base, replace(base, disturbance=base.disturbance.scaled(3.0))]
    runs = []
    for pc in plants:
        p = dp.Plant(arm, pc)
        runs.append((p, make(name, arm, spec, reference, 0.4, plant=p)))
    batch = simulate_batch([p for p, _ in runs], [c for _, c in runs], reference, 0.4)
    for pc, rb in zip(plants, batch, strict=True):
        _, rs = closed_loop(name, "ur5", pc, 0.4)
        assert rb.controller == rs.controller == name
        for field in FIELDS:
            np.testing.assert_allclose(
                getattr(rb, field), getattr(rs, field), rtol=0, atol=1e-9, err_msg=field
            )
    assert np.abs(batch[0].z1 - batch[1].z1).max() > 1e-7


@pytest.mark.parametrize("name", NEW)
def test_compute_gives_the_loops_torques(name):
    """A control loop of one's own (reset, then compute at each logged state) gives the
    torques the simulation applied."""
    ctl, r = closed_loop(name, "ur5", defaults_for(load_arm("ur5")).plant, 0.2)
    arm, spec, reference = setting("ur5")
    twin = make(name, arm, spec, reference, 0.2, plant=dp.Plant(arm))
    twin.reset(0.0, r.q[0], r.v[0])
    for k in range(r.n):
        u = twin.compute(r.t[k], r.q[k], r.v[k], reference.sample(r.t[k]))
        np.testing.assert_allclose(u, r.tau[k], rtol=1e-12, atol=1e-12 * np.abs(r.tau).max())
    np.testing.assert_allclose(twin.X, ctl.X, rtol=1e-9, atol=1e-9)
