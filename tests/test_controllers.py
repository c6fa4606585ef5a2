"""dobac_pin.controllers (with simulation): names, the control law, closed-loop runs, replay."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest
from numpy_reference import rk4_step

import dobac_pin as dp
from dobac_pin.control import ALIASES, CONTROLLERS, canonical_name
from dobac_pin.model import load_arm
from dobac_pin.studies import defaults_for

SHORT = 2.0  # [s]


def run(name: str, duration: float = SHORT, study=None):
    study = study or dp.paper_simulation()
    arm = study.load_arm()
    plant = dp.Plant(arm, study.plant)
    ctl = dp.make_controller(
        name, arm, study.law, study.reference, duration, plant=plant, gains=study.gains
    )
    return ctl, dp.simulate(plant, ctl, study.reference, duration)


# --- Names -------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "name, canonical",
    [
        ("controller1", "controller1"),
        ("dobac", "controller1"),
        ("controller2", "controller2"),
        ("ac", "controller2"),
        ("pd", "pd"),
        ("oracle", "oracle"),
    ],
)
def test_names_and_aliases_resolve(name, canonical):
    assert canonical_name(name) == canonical
    study = dp.paper_simulation()
    arm = study.load_arm()
    ctl = dp.make_controller(
        name, arm, study.law, study.reference, 1.0, plant=dp.Plant(arm), gains=study.gains
    )
    assert ctl.name == canonical


def test_aliases_table():
    assert ALIASES == {"dobac": "controller1", "ac": "controller2"}
    assert set(CONTROLLERS) == {
        "controller1",
        "dobac_model",
        "controller2",
        "dob",
        "pd",
        "ctc",
        "mob",
        "adrc",
        "dobac_eso",
        "oracle",
        "ilc",
        "ilc_pd",
    }


@pytest.mark.parametrize("name", ["controller3", "DOBAC", "", "pid"])
def test_unknown_name_raises(name):
    study = dp.paper_simulation()
    with pytest.raises(dp.ControllerNotFound) as info:
        dp.make_controller(
            name, study.load_arm(), study.law, study.reference, 1.0, gains=study.gains
        )
    assert info.value.name == name
    assert {"controller1", "controller2", "pd", "oracle", "dobac", "ac"} <= set(info.value.valid)
    assert "controller1" in str(info.value)


def test_oracle_needs_the_plant():
    study = dp.paper_simulation()
    with pytest.raises(ValueError, match="plant"):
        dp.make_controller(
            "oracle", study.load_arm(), study.law, study.reference, 1.0, gains=study.gains
        )


def test_controller2_has_no_observer():
    study = dp.paper_simulation()
    arm = study.load_arm()
    c1 = dp.make_controller("controller1", arm, study.law, study.reference, 1.0, gains=study.gains)
    c2 = dp.make_controller("controller2", arm, study.law, study.reference, 1.0, gains=study.gains)
    assert c1.observer is not None and c1.observer.a == 20.0
    assert c2.observer is None
    assert c1.estimator.beta == c2.estimator.beta == 100.0
    assert c1.actor.Wa.shape == (10, 2) and c1.critic.Wc.shape == (10,)


def test_component_states_are_views_of_one_buffer(rng):
    """The step takes the controller's state as one buffer; the components' arrays are
    views of it, and assigning to one copies into it (a new array would be lost)."""
    study = dp.paper_simulation()
    ctl = dp.make_controller(
        "controller1", study.load_arm(), study.law, study.reference, 1.0, gains=study.gains
    )
    parts = (ctl.actor.Wa, ctl.critic.Wc, ctl.observer.h, ctl.estimator.x2_hat, ctl.out)
    assert all(np.shares_memory(x, ctl._X) for x in parts)
    assert not any(np.shares_memory(a, b) for i, a in enumerate(parts) for b in parts[i + 1 :])
    Wa = rng.normal(size=(10, 2))
    ctl.actor.Wa = Wa
    assert np.shares_memory(ctl.actor.Wa, ctl._X)
    np.testing.assert_array_equal(ctl.actor.Wa, Wa)
    ctl.reset(0.0, np.zeros(2), np.array([0.1, -0.2]))
    assert np.shares_memory(ctl.actor.Wa, ctl._X) and not ctl.actor.Wa.any()
    np.testing.assert_array_equal(ctl.observer.h, -20.0 * np.array([0.1, -0.2]))
    with pytest.raises(ValueError, match=r"Actor.Wa has shape \(10, 2\)"):
        ctl.actor.Wa = np.zeros((10, 3))
    with pytest.raises(ValueError, match="Critic.Wc"):
        ctl.critic.Wc = np.zeros(11)


@pytest.mark.parametrize("name", ["controller1", "pd"])
def test_what_the_step_packs_cannot_be_rebound(name):
    study = dp.paper_simulation()
    ctl = dp.make_controller(
        name, study.load_arm(), study.law, study.reference, 1.0, gains=study.gains
    )
    for attr, value in (
        ("law", study.law.replace(k1=1.0)),
        ("gains", ctl.gains),
        ("dt", 1e-3),
        ("effort_limit", np.ones(2)),
        ("limited", False),
    ):
        with pytest.raises(AttributeError, match=f"{attr} is fixed at construction"):
            setattr(ctl, attr, value)
    with pytest.raises(ValueError, match="read-only"):
        ctl.effort_limit[0] = 1.0
    ctl.M = np.eye(2)  # the tick's diagnostics stay assignable


def test_a_deep_copy_keeps_its_own_buffer_and_continues_identically(rng):
    import copy
    from operator import attrgetter

    study = dp.paper_simulation()
    ctl = dp.make_controller(
        "controller1", study.load_arm(), study.law, study.reference, 1.0, gains=study.gains
    )
    ctl.reset(0.0, np.zeros(2), np.zeros(2))
    ref = study.reference
    q, v = np.array([0.1, -0.2]), np.array([0.3, 0.1])
    for k in range(5):
        ctl.compute(k * 5e-4, q, v, ref.sample(k * 5e-4))
    twin = copy.deepcopy(ctl)
    for part in ("actor.Wa", "critic.Wc", "observer.h", "estimator.x2_hat", "out"):
        a, b = (attrgetter(part)(c) for c in (ctl, twin))
        assert np.shares_memory(b, twin._X) and not np.shares_memory(b, ctl._X), part
        np.testing.assert_array_equal(a, b)
    for k in range(5, 10):
        np.testing.assert_array_equal(
            ctl.compute(k * 5e-4, q, v, ref.sample(k * 5e-4)),
            twin.compute(k * 5e-4, q, v, ref.sample(k * 5e-4)),
        )
    np.testing.assert_array_equal(ctl.actor.Wa, twin.actor.Wa)
    assert ctl.actor.Wa.any()


# --- Closed-loop runs --------------------------------------------------------------------
def test_oracle_tracks_the_paper_reference():
    _, r = run("oracle")
    assert np.abs(r.z1).max() < 1e-4
    np.testing.assert_array_equal(r.lumped_hat, r.xi_hat)  # nothing learned: all in xi_hat
    assert not r.f_hat.any()


@pytest.mark.parametrize("name", ["pd", "controller1", "controller2"])
def test_runs_with_finite_outputs(name):
    _, r = run(name)
    assert r.n == int(round(SHORT / 5e-4)) and r.controller == name
    assert r.q.shape == (r.n, 2) and r.tau.shape == (r.n, 2)
    for field in (
        "q",
        "v",
        "tau",
        "z1",
        "lumped_true",
        "lumped_hat",
        "value",
        "wa_norm",
        "wc_norm",
    ):
        assert np.all(np.isfinite(getattr(r, field))), field
    assert np.abs(r.z1).max() < 0.1  # it tracks, roughly: the reference swings 0.6-0.8 rad
    if name == "pd":
        np.testing.assert_array_equal(r.lumped_hat, 0.0)
    else:
        assert r.wa_norm[-1] > 0 and r.wc_norm[-1] > 0  # it learned something
    if name != "controller1":
        np.testing.assert_array_equal(r.xi_hat, 0.0)


def test_controller1_beats_controller2_and_pd(paper_run_controller1):
    _, r1 = paper_run_controller1
    _, r2 = run("controller2")
    _, rpd = run("pd")
    late = r1.t >= 1.0
    m1, m2, mpd = (np.abs(r.z1[late]).max(axis=0) for r in (r1, r2, rpd))
    assert np.all(m1 < m2) and np.all(m1 < mpd)


def test_controller1_estimate_follows_the_truth(paper_run_controller1):
    """After the observer's transient, f_hat + xi_hat tracks f + d (DOBAC.md Figs. 4-5)."""
    _, r = paper_run_controller1
    rel = dp.estimate_rel_rms(r, 1.0)
    assert np.all(rel < 0.2)


@pytest.mark.parametrize("name", ["controller1", "controller2"])
def test_runs_on_the_single_link_rig(name):
    _, r = run(name, duration=1.0, study=dp.paper_payload(0.5))
    assert np.all(np.isfinite(r.tau)) and r.tau.shape == (r.n, 1)
    assert np.abs(r.z1).max() < 0.01


# --- Controller 1's law, by hand ---------------------------------------------------------
def test_controller1_tick_by_hand(paper_model, rng):
    """u = M(q)(yr'' - k1 z1' - k2 z2 - f_hat - xi_hat), and Eqs. (7), (16), (20), (22).

    The state is far off the reference, so the torque would exceed the URDF's effort
    limits: saturation (tested separately) is switched off to check the equations alone.
    """
    study = dp.paper_simulation()
    law, gains = study.law.replace(torque_limits=False), study.gains["controller1"]
    ctl = dp.make_controller(
        "controller1", study.load_arm(), law, study.reference, 5.0, gains=gains
    )
    # the law's and the controller's numbers by the paper's symbols (a: the observer gain)
    c = SimpleNamespace(**vars(law), **vars(gains), a=gains.observer_bandwidth)
    ctl.reset(0.0, np.zeros(2), np.zeros(2))
    # give every internal state a non-trivial value
    ctl.actor.Wa = rng.normal(size=(10, 2))
    ctl.critic.Wc = rng.normal(size=10)
    ctl.observer.h = rng.normal(size=2)
    ctl.estimator.x2_hat = rng.normal(size=2)
    Wa, Wc = ctl.actor.Wa.copy(), ctl.critic.Wc.copy()
    h, x2_hat = ctl.observer.h.copy(), ctl.estimator.x2_hat.copy()

    t, q, v = 1.3, np.array([0.45, -0.3]), np.array([0.8, -1.1])
    A, w = np.array([0.6, 0.8]), 3.14
    e, de, dde = 1 - np.exp(-t), np.exp(-t), -np.exp(-t)
    sn, cs = np.sin(w * t), np.cos(w * t)
    yr = A * sn * e
    yr_d = A * w * cs * e + A * sn * de
    yr_dd = -A * w * w * sn * e + 2 * A * w * cs * de + A * sn * dde

    z1 = q - yr
    z1_d = v - yr_d
    z2 = z1_d + c.k1 * z1
    rbf_a = ctl.actor.rbf
    xa = np.concatenate((q, v))
    d_a = (xa - rbf_a.offset) / rbf_a.scale - rbf_a.centers
    phi_a = np.exp(-np.sum(d_a**2, axis=1) / c.actor_rbf.width**2)
    f_hat = Wa.T @ phi_a
    xi_hat = h + c.a * v
    gu = yr_dd - c.k1 * z1_d - c.k2 * z2 - f_hat - xi_hat
    u_expected = paper_model.M(q) @ gu

    u = ctl.compute(t, q, v, study.reference.sample(t))
    np.testing.assert_allclose(u, u_expected, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(ctl.f_hat, f_hat, rtol=1e-12)
    np.testing.assert_allclose(ctl.xi_hat, xi_hat, rtol=1e-12)

    # the learning and estimation steps of the same tick (explicit Euler over dt)
    dt = c.dt
    centers_c = ctl.critic.rbf.centers
    d_c = z1 / c.critic_scale - centers_c
    phi_c = np.exp(-np.sum(d_c**2, axis=1) / c.critic_rbf.width**2)
    dphi_c = -2 / c.critic_rbf.width**2 * phi_c[:, None] * d_c / c.critic_scale
    V = Wc @ phi_c
    K = dphi_c @ z1_d - c.gamma * phi_c
    r = z1 @ (np.array(c.Q) * z1) + u @ (np.array(c.R) * u)
    e_c = r + Wc @ K
    x2_tilde = x2_hat - v
    K_V = np.full(2, c.K_V[0])
    assert ctl.value == pytest.approx(V, rel=1e-12)
    np.testing.assert_allclose(ctl.critic.Wc, Wc + dt * (-c.kc1 * e_c * K - c.kc2 * Wc), rtol=1e-10)
    Wa_dot = (
        -c.ka1 * np.outer(phi_a, K_V * V + f_hat) - c.ka2 * Wa - c.ka3 * np.outer(phi_a, x2_tilde)
    )
    np.testing.assert_allclose(ctl.actor.Wa, Wa + dt * Wa_dot, rtol=1e-10)
    h_dot = -c.a * (h + c.a * v) - c.a * (f_hat + gu)
    np.testing.assert_allclose(ctl.observer.h, h + dt * h_dot, rtol=1e-10)
    x2_dot = gu + f_hat + xi_hat - c.beta * x2_tilde
    np.testing.assert_allclose(ctl.estimator.x2_hat, x2_hat + dt * x2_dot, rtol=1e-10)


def test_reset_clears_learned_state(rng):
    study = dp.paper_simulation()
    ctl = dp.make_controller(
        "controller1", study.load_arm(), study.law, study.reference, 1.0, gains=study.gains
    )
    ctl.actor.Wa = rng.normal(size=(10, 2))
    ctl.critic.Wc = rng.normal(size=10)
    v0 = np.array([0.1, -0.2])
    ctl.reset(0.0, np.zeros(2), v0)
    assert ctl.weight_norms() == (0.0, 0.0)
    np.testing.assert_allclose(ctl.observer.estimate(v0), 0.0, atol=1e-15)
    np.testing.assert_array_equal(ctl.estimator.error(v0), 0.0)


# --- Replay on the paper's analytic model ------------------------------------------------
def test_replay_on_the_analytic_model(paper_run_controller1, paper_model):
    """The logged torques, held over each period, drive the paper's printed model
    (M, C of Sec. 4, F = diag(5.3, 1.1) v, tau_d = [3 sin t, 0.2 sin t]) through the
    logged angles: the plant is that model and nothing else."""
    study, r = paper_run_controller1
    dt = study.law.dt
    assert r.dt == dt
    f = paper_model.acceleration
    q, v = r.q[0].copy(), r.v[0].copy()
    q_replay = np.empty_like(r.q)
    for k in range(r.n):
        q_replay[k] = q
        q, v = rk4_step(f, r.t[k], q, v, r.tau[k], dt)
    np.testing.assert_allclose(q_replay, r.q, rtol=0, atol=1e-8)
    # and the logged ground truth is v' - M^-1 tau of that model
    k = r.n // 2
    a_true = f(r.t[k], r.q[k], r.v[k], r.tau[k])
    lumped = a_true - np.linalg.solve(paper_model.M(r.q[k]), r.tau[k])
    np.testing.assert_allclose(r.lumped_true[k], lumped, rtol=1e-9, atol=1e-9)


def test_simulate_rejects_bad_durations():
    study = dp.paper_simulation()
    arm = study.load_arm()
    ctl = dp.make_controller("pd", arm, study.law, study.reference, 1.0, gains=study.gains)
    for duration in (0.0, -1.0, np.nan, 1e-4):
        with pytest.raises(dp.ConfigError, match="duration"):
            dp.simulate(dp.Plant(arm, study.plant), ctl, study.reference, duration)


def test_simulate_stops_beyond_max_velocity():
    """A velocity beyond the bound stops the run; the error carries the trajectory so far."""
    study = dp.paper_simulation()
    arm = study.load_arm()
    ctl = dp.make_controller("pd", arm, study.law, study.reference, 1.0, gains=study.gains)
    with pytest.raises(dp.DivergenceError) as info:
        dp.simulate(
            dp.Plant(arm, study.plant),
            ctl,
            study.reference,
            1.0,
            v0=np.array([5.0, 0.0]),
            max_velocity=2.0,
        )
    err = info.value
    assert err.quantity == "velocity" and err.joint in ("joint1", "joint2")
    assert err.result is not None and 0 < err.result.n < 2000
    assert err.time == pytest.approx(err.result.n * 5e-4)
    np.testing.assert_array_equal(err.result.v[0], [5.0, 0.0])


def test_saturation_clips_at_the_effort_limits_and_feeds_the_observer_the_applied_torque():
    """Anti-windup: with the torque clipped, the observer and estimator see g u_sat."""
    study = dp.paper_simulation()
    arm = study.load_arm()
    ctl = dp.make_controller("controller1", arm, study.law, study.reference, 5.0, gains=study.gains)
    q, v = np.array([0.45, -0.3]), np.array([0.8, -1.1])
    ctl.reset(0.0, q, v)
    h0, x2_hat0 = ctl.observer.h.copy(), ctl.estimator.x2_hat.copy()
    ref = study.reference.sample(1.3)
    u = ctl.compute(1.3, q, v, ref)
    limit = np.asarray(arm.model.effortLimit)
    assert np.any(np.abs(ctl.u_demand) > limit)  # the law asked for more than the motor has
    np.testing.assert_array_equal(u, np.clip(ctl.u_demand, -limit, limit))
    gu_applied = arm.minverse(q) @ u
    a, dt = study.gains["controller1"].observer_bandwidth, study.law.dt
    f_hat = np.zeros(2)  # zero actor weights at reset
    np.testing.assert_allclose(
        ctl.observer.h, h0 + dt * (-a * (h0 + a * v) - a * (f_hat + gu_applied))
    )
    xi_hat = h0 + a * v
    expected_x2 = x2_hat0 + dt * (
        gu_applied + f_hat + xi_hat - study.gains["controller1"].beta * (x2_hat0 - v)
    )
    np.testing.assert_allclose(ctl.estimator.x2_hat, expected_x2)


def test_fused_loop_is_not_disturbed_by_a_callback_that_uses_the_plant():
    """The fused loop keeps its RK4 state in a buffer of its own."""
    study = dp.paper_simulation()
    arm = study.load_arm()
    runs = []
    for fused in (True, False):
        plant = dp.Plant(arm, study.plant)
        ctl = dp.make_controller(
            "controller1", arm, study.law, study.reference, 0.2, gains=study.gains
        )

        def peek(k, n, plant=plant):
            plant.step(0.0, np.ones(2), np.ones(2), np.ones(2), 5e-4)

        runs.append(dp.simulate(plant, ctl, study.reference, 0.2, fused=fused, progress=peek))
    np.testing.assert_array_equal(runs[0].q, runs[1].q)


def test_a_degenerate_nominal_model_raises_instead_of_skipping_the_anti_windup():
    """A link without inertia makes M singular: the anti-windup solve cannot be done, and
    saying so beats feeding the observer the unsaturated torque."""
    import pinocchio as pin

    study = dp.paper_simulation()
    arm = study.load_arm()
    arm.model.inertias[2] = pin.Inertia.Zero()
    ctl = dp.make_controller("controller1", arm, study.law, study.reference, 5.0, gains=study.gains)
    q, v = np.array([0.45, -0.3]), np.array([0.8, -1.1])
    ctl.reset(0.0, q, v)
    with pytest.raises(dp.ModelError, match="not positive definite"):
        ctl.compute(1.3, q, v, study.reference.sample(1.3))  # saturates (test above)


@pytest.mark.parametrize("name", ["controller1", "controller2", "pd", "oracle"])
@pytest.mark.parametrize("robot", ["two_link_planar", "ur5"])
def test_fused_loop_gives_the_generic_loops_numbers(name, robot):
    """simulate's fused compiled tick (the registry's dispatch to the controller's kernel,
    the plant's RK4 stages driven by the loop) is the same computation as the stepper
    tick (the controller class's own kernel, the plant's own stepper)."""
    arm = load_arm(robot)
    settings = defaults_for(arm)
    reference = settings.build_reference(arm)
    runs = []
    for fused in (True, False):
        plant = dp.Plant(arm, settings.plant)
        ctrl = dp.make_controller(
            name, arm, settings.law, reference, 1.0, plant=plant, gains=settings.gains
        )
        runs.append(dp.simulate(plant, ctrl, reference, 1.0, fused=fused))
    for field in (
        "q",
        "v",
        "tau",
        "z1",
        "lumped_true",
        "lumped_hat",
        "value",
        "wa_norm",
        "wc_norm",
        "saturated",
    ):
        np.testing.assert_array_equal(getattr(runs[0], field), getattr(runs[1], field))


def test_every_registered_controller_is_reached_through_the_dispatch():
    """Each entry's code stands for its class's kernel (KERNELS, from KERNEL_CLASSES), and
    controller_step(code, ...) and the fused tick's start specialised to that code
    (TICK_STARTS[code]) both run that kernel, to the bit."""
    from dobac_pin.control.registry import (
        KERNEL_CLASSES,
        KERNELS,
        REGISTRY,
        controller_step,
        kernel_code,
    )
    from dobac_pin.sim._kernels import TICK_STARTS

    study = dp.paper_simulation()
    arm = study.load_arm()
    plant = dp.Plant(arm, study.plant)
    q, v = np.array([0.3, -0.2]), np.array([0.5, 0.1])
    ref = study.reference.sample(0.7)
    REF = np.ascontiguousarray(np.stack([ref.s, ref.s_dot, ref.s_ddot])[None])  # tick 0
    assert len(KERNELS) == len(TICK_STARTS) == len(KERNEL_CLASSES)
    # every kernel class has an entry; an entry's class is one of them or runs one's
    # kernel (ILC's on adrc's and pd's)
    assert set(KERNEL_CLASSES) <= {e.cls for e in REGISTRY.values()}
    assert {e.cls.kernel for e in REGISTRY.values()} == set(KERNELS)
    for entry in REGISTRY.values():
        gains = study.gains_for(entry.name, arm)
        a, b, c = (entry.build(arm, study.law, gains, study.reference, 1.0, plant) for _ in "abc")
        assert kernel_code(a) == entry.code and isinstance(a, entry.cls)
        assert KERNELS[entry.code] is entry.cls.kernel
        for ctl in (a, b, c):
            ctl.reset(0.0, q, v)
        M = pin.crba(arm.model, arm.data, q)
        for ctl in (a, b, c):
            ctl.model_terms(0.7, q, v)  # into the state (the oracle's true-model terms)
        a.kernel(a.P, a.X, q, v, ref.s, ref.s_dot, ref.s_ddot, M)
        controller_step(entry.code, b.P, b.X, q, v, ref.s, ref.s_dot, ref.s_ddot, M)
        B, E = np.zeros((8, arm.nv)), plant.E
        B[0], B[1] = q, v
        TICK_STARTS[entry.code](0, 0.7, c.P, c.X, REF, M, B, E)
        np.testing.assert_array_equal(a.X, b.X)
        np.testing.assert_array_equal(a.X, c.X)
        assert np.any(a.out != 0.0)


def test_fused_loop_stops_on_divergence_with_the_trajectory():
    study = dp.paper_simulation()
    arm = study.load_arm()
    plant = dp.Plant(arm, study.plant)
    ctrl = dp.make_controller(
        "controller1", arm, study.law, study.reference, 1.0, gains=study.gains
    )
    with pytest.raises(dp.DivergenceError) as err:
        dp.simulate(plant, ctrl, study.reference, 1.0, v0=np.array([0.0, 50.0]), max_velocity=40.0)
    assert err.value.joint == "joint2" and err.value.result.n >= 1


def test_the_oracle_reads_its_plant_and_refuses_another():
    """The oracle reads the truth of the plant it was built with (payload attached: its
    estimate stays the truth); simulating it against another plant is refused. A
    plant's config is fixed, so its truth cannot change under the oracle."""
    from dataclasses import replace

    study = dp.paper_simulation()
    arm = study.load_arm()
    plant = dp.Plant(arm, replace(study.plant, payloads=(dp.Payload(1.0, "tool"),)))
    oracle = dp.make_controller(
        "oracle", arm, study.law, study.reference, 0.3, plant=plant, gains=study.gains
    )
    with pytest.raises(AttributeError, match="fixed at construction"):
        plant.config = study.plant
    result = dp.simulate(plant, oracle, study.reference, 0.3)
    assert np.abs(result.lumped_hat - result.lumped_true).max() < 1e-9
    with pytest.raises(dp.ConfigError, match="another plant"):
        dp.simulate(dp.Plant(arm, study.plant), oracle, study.reference, 0.3)


def test_a_reference_of_another_arm_and_a_non_finite_state_are_reported():
    study = dp.paper_simulation()
    arm = study.load_arm()
    one_joint = dp.RampedSine(amplitude=(0.1,))
    with pytest.raises(dp.ConfigError, match="2 joints"):
        dp.make_controller("dobac", arm, study.law, one_joint, 1.0, gains=study.gains)
    plant = dp.Plant(arm, study.plant)
    ctrl = dp.make_controller("pd", arm, study.law, study.reference, 1.0, gains=study.gains)
    with pytest.raises(dp.ConfigError, match="joints"):
        dp.simulate(plant, ctrl, one_joint, 0.1)
    with pytest.raises(dp.DivergenceError) as err:
        dp.simulate(plant, ctrl, study.reference, 0.1, q0=np.array([np.nan, 0.0]))
    assert err.value.quantity in ("velocity", "configuration")
