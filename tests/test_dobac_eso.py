"""dobac_eso, DOBAC's actor on ADRC's ESO: its kernel against a NumPy transcription of its
equations, its observer against adrc's, the projection, the guard, convergence over
episodes, a transfer beyond the trained box, and its learned state through the file."""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pinocchio as pin
import pytest

import dobac_pin as dp
from dobac_pin.control.dobac_eso import BoxGuardWarning, DobacEsoController, DobacEsoGains
from dobac_pin.control.eso_actor import guard_fade
from dobac_pin.control.registry import REGISTRY, make_controller
from dobac_pin.control.state_file import ControllerState
from dobac_pin.exceptions import ConfigError
from dobac_pin.studies.episodes import run_episodes, transfer
from dobac_pin.studies.runner import build_run


def _paper(duration: float, **gains):
    spec = dp.paper_simulation().with_duration(duration)
    return spec.with_gains({f"dobac_eso.{k}": v for k, v in gains.items()}) if gains else spec


# --- The kernel against its equations ---------------------------------------------------
def numpy_tick(c: DobacEsoController, st: dict, q, v, s, sd, sdd, M):
    """One tick of dobac_eso written out in NumPy from the module's equations (reference
    input, no saturation); ``st`` holds Wa, Z and started and is advanced."""
    law, g = c.law, c.gains
    k1, k2, dt = law.k1, law.k2, law.dt
    z1 = q - c.arm.q_home - s
    z1d = v - sd
    w = sdd - k1 * z1d - k2 * (z1d + k1 * z1)
    xa = np.concatenate((s, sd))
    offset, scale = c.own_params("actor_offset"), c.own_params("actor_scale")
    centres = c.own_params("actor_centers")
    x = (xa - offset) / scale
    excess = max(0.0, float(np.max(np.maximum(centres.min(0) - x, x - centres.max(0)))))
    m, width = g.guard_margin, g.guard_width
    if excess <= m:
        fade = 1.0
    elif excess >= m + width:
        fade = 0.0
    else:
        fade = 0.5 * (1 + math.cos(math.pi * (excess - m) / width))
    phi = np.exp(-np.sum((x - centres) ** 2, axis=1) / g.actor_rbf.width**2)
    f_hat = fade * st["Wa"].T @ phi
    if not st["started"]:
        st["Z"] = np.array([z1, z1d, np.zeros_like(z1)])
        st["started"] = True
    Z = st["Z"]
    xi = Z[2].copy()
    gu = w - f_hat - xi
    M_full = np.triu(M) + np.triu(M, 1).T
    u = M_full @ gu
    e = np.sign(xi) * np.maximum(np.abs(xi) - g.dead_zone, 0.0)
    Wa = (1 - dt * g.ka2) * st["Wa"] + dt * fade * g.ka3 / (1 + phi @ phi) * np.outer(phi, e)
    norm = np.linalg.norm(Wa)
    if norm > g.weight_bound:
        Wa *= g.weight_bound / norm
        st["projected"] += 1
    st["Wa"] = Wa
    l1, l2, l3 = 3 * g.bandwidth, 3 * g.bandwidth**2, g.bandwidth**3
    err = Z[0] - z1
    Z_new = Z.copy()
    Z_new[0] += dt * (Z[1] - l1 * err)
    Z_new[1] += dt * (Z[2] + (gu + f_hat - sdd) - l2 * err)
    Z_new[2] += dt * (-l3 * err)
    st["Z"] = Z_new
    return u, f_hat, xi, fade


def test_the_kernel_is_its_equations_tick_by_tick():
    """Random states and references near the guard's edge (the fade between 0 and 1 on
    some ticks), random initial weights, a dead-zone and a ball the weights reach."""
    rng = np.random.default_rng(0)
    arm = dp.load_arm("two_link_planar")
    law = dp.LawConfig(torque_limits=False)
    gains = DobacEsoGains(
        bandwidth=300.0, ka3=40.0, ka2=0.05, weight_bound=2.0, dead_zone=0.3, guard_margin=0.1
    )
    reference = dp.RampedSine(amplitude=(0.6, 0.8))
    c = make_controller("dobac_eso", arm, law, reference, 5.0, gains=gains)
    c.reset(0.0, arm.q_home, np.zeros(2))
    W0 = rng.normal(0.0, 0.3, c.Wa.shape)
    c.Wa[...] = W0
    st = {"Wa": W0.copy(), "Z": None, "started": False, "projected": 0}
    fades = []
    for k in range(40):
        q = arm.q_home + rng.normal(0.0, 0.3, 2)
        v = rng.normal(0.0, 1.0, 2)
        s, sd, sdd = rng.normal(0.0, 0.8, 2), rng.normal(0.0, 2.4, 2), rng.normal(0.0, 5.0, 2)
        M = pin.crba(arm.model, arm.data, q).copy()
        u_ref, f_ref, xi_ref, fade = numpy_tick(c, st, q, v, s, sd, sdd, M)
        u = c.compute(k * law.dt, q, v, dp.ReferenceSample(s, sd, sdd))
        np.testing.assert_allclose(u, u_ref, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(c.f_hat, f_ref, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(c.xi_hat, xi_ref, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(c.Wa, st["Wa"], rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(c.z_hat, st["Z"], rtol=1e-10, atol=1e-9)
        assert c.fade == pytest.approx(fade, abs=1e-14)
        assert np.linalg.norm(c.Wa) <= 2.0 * (1 + 1e-12)
        fades.append(fade)
    fades = np.array(fades)
    assert (fades == 1.0).any() and (fades == 0.0).any() and ((fades > 0) & (fades < 1)).any()
    assert st["projected"] > 0  # the ball was reached: the projection ran


def test_without_learning_its_observer_is_adrcs_eso_to_the_last_bit():
    """ka3 = 0 and zero weights: f_hat is exactly 0 and the ESO is adrc's at the same
    bandwidth, so the runs are the same, every tick."""
    spec = _paper(0.5, bandwidth=250.0, ka3=0.0).with_gains({"adrc.bandwidth": 250.0})
    arm = spec.load_arm()
    runs = {}
    for name in ("adrc", "dobac_eso"):
        plant, controller, reference = build_run(spec, name, arm)
        runs[name] = dp.simulate(plant, controller, reference, spec.duration)
    assert np.array_equal(runs["adrc"].u, runs["dobac_eso"].u)
    assert np.array_equal(runs["adrc"].xi_hat, runs["dobac_eso"].xi_hat)
    assert not runs["dobac_eso"].f_hat.any()


# --- Robust adaptation and the guard ----------------------------------------------------
def test_the_projection_keeps_the_weights_in_their_ball():
    spec = _paper(1.0, weight_bound=0.5, ka2=0.0)
    arm = spec.load_arm()
    plant, controller, reference = build_run(spec, "dobac_eso", arm)
    result = dp.simulate(plant, controller, reference, spec.duration)
    assert result.wa_norm.max() <= 0.5 * (1 + 1e-12)
    assert result.wa_norm.max() >= 0.5 * (1 - 1e-9)  # it reached the bound: projected
    assert np.linalg.norm(controller.Wa) <= 0.5 * (1 + 1e-12)


def test_the_guard_fades_from_one_inside_to_zero_beyond():
    lo, hi = np.array([-1.0, -0.5]), np.array([1.0, 0.5])  # the centres' span
    offset, scale = np.zeros(2), np.ones(2)  # the input already normalised
    margin, width = 0.25, 0.25

    def fade(x):
        return guard_fade(np.array(x, dtype=float), offset, scale, lo, hi, margin, width)

    for x in ((0.0, 0.0), (1.25, 0.0), (-1.0, 0.75), (0.9, -0.6)):  # within the margin
        assert fade(x) == 1.0
    for x in ((1.5, 0.0), (0.0, -1.0), (3.0, 3.0)):  # beyond margin + width
        assert fade(x) == 0.0
    between = [fade((1.25 + d, 0.0)) for d in np.linspace(0.01, 0.24, 12)]
    assert all(0.0 < f < 1.0 for f in between)
    assert all(
        a > b for a, b in zip(between, between[1:], strict=False)
    )  # it falls as the input leaves
    assert fade((1.375, 0.0)) == pytest.approx(0.5, abs=1e-15)
    # the normalisation applies first: x = 2.75 at offset 0.5, scale 2 is 1.125, inside
    assert (
        guard_fade(np.array([2.75, 0.0]), np.array([0.5, 0.0]), 2 * scale, lo, hi, 0.25, 0.25)
        == 1.0
    )


def test_beyond_its_box_the_actor_neither_acts_nor_learns():
    """Trained on the paper's reference, then fed one of 1.5 times its amplitude and
    rate: on every tick whose input lies beyond the span, f_hat is 0 and the weights do
    not move (ka2 = 0 here, so nothing else moves them)."""
    spec = _paper(2.0, ka2=0.0)
    arm = spec.load_arm()
    plant, controller, reference = build_run(spec, "dobac_eso", arm)
    dp.simulate(plant, controller, reference, spec.duration)
    assert np.linalg.norm(controller.Wa) > 0.1  # it learned something to keep
    wide = dataclasses.replace(reference, amplitude=(0.9, 1.2), omega=(4.71,))
    beyond = 0
    for k in range(4000):
        ref = wide.sample(k * controller.dt)
        W = controller.Wa.copy()
        controller.compute(k * controller.dt, arm.configuration(ref.s), ref.s_dot, ref)
        if controller.fade == 0.0:
            beyond += 1
            assert not controller.f_hat.any()
            assert np.array_equal(controller.Wa, W)
    assert beyond > 400


def test_a_state_whose_box_the_reference_leaves_is_refused_and_the_run_is_from_zero():
    spec = _paper(2.0)
    arm = spec.load_arm()
    plant, controller, reference = build_run(spec, "dobac_eso", arm)
    trained = run_episodes(plant, controller, reference, spec.duration, 1).state
    wide = dataclasses.replace(reference, amplitude=(0.9, 1.2), omega=(4.71,))
    _, fresh, _ = build_run(spec, "dobac_eso", arm, wide)
    own = {n: fresh.own_params(n).copy() for n in fresh.learned_params}
    with pytest.warns(BoxGuardWarning, match="leaves the learned state's box"):
        trained.apply(fresh, part="learned")
    assert fresh.refused > fresh.gains.guard_margin
    for name, value in own.items():  # the run keeps its own normalisation and centres
        assert np.array_equal(fresh.own_params(name), value)
    start = wide.sample(0.0)
    fresh.restart(0.0, arm.configuration(start.s), start.s_dot)
    assert not fresh.Wa.any()
    with pytest.warns(BoxGuardWarning):
        curves = transfer(spec, "dobac_eso", arm, wide, trained)
    assert curves["from_trained"][0]["Mz"] == curves["from_zero"][0]["Mz"]
    # inside its box a state is taken as it is
    small = dataclasses.replace(reference, amplitude=(0.36, 0.48), omega=(1.88,))
    _, inside, _ = build_run(spec, "dobac_eso", arm, small)
    trained.apply(inside, part="learned")
    assert inside.refused is None and inside.box_excess() == 0.0
    assert np.array_equal(inside.own_params("actor_offset"), trained.params["actor_offset"])


# --- Learning over episodes -------------------------------------------------------------
def test_the_2dof_arms_error_falls_over_episodes():
    """Ideal sensing (where the estimate sets the error), nodes of width 1: Mz of the
    worst joint falls every episode, by 30 % over four, and the actor carries most of
    f + d."""
    spec = _paper(3.0).with_gains({"dobac_eso.actor_rbf.width": 1.0})
    arm = spec.load_arm()
    plant, controller, reference = build_run(spec, "dobac_eso", arm)
    done = run_episodes(plant, controller, reference, spec.duration, 4)
    mz = [r["Mz_max"] for r in done.records]
    assert all(b < a for a, b in zip(mz, mz[1:], strict=False))
    assert mz[3] < 0.7 * mz[0]
    assert done.records[-1]["actor_share"] > 0.7


def test_a_state_trained_in_the_box_runs_another_reference_inside_it_no_worse():
    """Trained on the paper's reference, run on a smaller, slower one (inside the
    training's box): no worse than learning it from zero."""
    spec = _paper(3.0)
    arm = spec.load_arm()
    plant, controller, reference = build_run(spec, "dobac_eso", arm)
    trained = run_episodes(plant, controller, reference, spec.duration, 2).state
    small = dataclasses.replace(reference, amplitude=(0.36, 0.48), omega=(1.88,))
    curves = transfer(spec, "dobac_eso", arm, small, trained)
    assert curves["from_trained"][0]["Mz_max"] <= curves["from_zero"][0]["Mz_max"]


# --- The learned state --------------------------------------------------------------------
def test_the_learned_state_brings_its_centres_and_the_span_must_be_theirs():
    """Centres on the training reference's path: another reference's controller has
    others, and takes the state's with its weights."""
    spec = _paper(0.5, actor_centres="trajectory")
    arm = spec.load_arm()
    plant, controller, reference = build_run(spec, "dobac_eso", arm)
    dp.simulate(plant, controller, reference, spec.duration)
    state = ControllerState.of(controller)
    other = dataclasses.replace(reference, amplitude=(0.3, 0.2), omega=(1.0,))
    _, fresh, _ = build_run(spec, "dobac_eso", arm, other)
    assert not np.array_equal(
        fresh.own_params("actor_centers"), controller.own_params("actor_centers")
    )
    state.apply(fresh, part="learned")
    for name in DobacEsoController.learned_params:
        assert np.array_equal(fresh.own_params(name), controller.own_params(name))
    assert np.array_equal(fresh.rbf.centers, controller.own_params("actor_centers"))
    np.testing.assert_array_equal(fresh.Wa, controller.Wa)
    with pytest.raises(ConfigError, match="span"):
        fresh.set_learned_params({"span_lo": np.zeros(4)})


def test_its_gains_are_refused_when_bad_and_follow_their_rule():
    with pytest.raises(ConfigError, match="actor_input"):
        DobacEsoGains(actor_input="both")
    with pytest.raises(ConfigError, match="weight_bound"):
        DobacEsoGains(weight_bound=0.0)
    arm = dp.load_arm("two_link_planar")
    law = dp.LawConfig()
    assert (
        DobacEsoGains.for_arm(arm, law).bandwidth
        == 400.0
        == dp.AdrcGains.for_arm(arm, law).bandwidth
    )
    entry = REGISTRY["dobac_eso"]
    assert entry.learns and entry.gains is DobacEsoGains and not entry.arena


def test_a_state_is_accepted_on_the_reference_it_was_trained_on():
    """The guard holds a state to the span of its centres and of its trained box: on its
    own reference it is never refused, though the path's centres miss its peaks (50
    samples of the path) and the margin is 0."""
    spec = _paper(0.5, actor_centres="trajectory", guard_margin=0.0)
    arm = spec.load_arm()
    plant, controller, reference = build_run(spec, "dobac_eso", arm)
    dp.simulate(plant, controller, reference, spec.duration)
    _, fresh, _ = build_run(spec, "dobac_eso", arm, reference)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a BoxGuardWarning would fail the test
        ControllerState.of(controller).apply(fresh, part="learned")
    assert fresh.refused is None and fresh.box_excess() == 0.0
    np.testing.assert_array_equal(fresh.Wa, controller.Wa)
