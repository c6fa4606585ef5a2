"""Batched rollouts equal the same runs made one by one, and fail cleanly."""

from dataclasses import replace

import numpy as np
import pytest

import dobac_pin as dp
from dobac_pin.sim.batch import simulate_batch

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


@pytest.fixture(scope="module")
def study():
    return dp.paper_simulation()


def build(arm, study, name="controller1", law=None, plant=None, duration=1.0, gains=None):
    p = dp.Plant(arm, plant or study.plant)
    c = dp.make_controller(
        name, arm, law or study.law, study.reference, duration, plant=p, gains=gains or study.gains
    )
    return p, c


def test_a_batch_equals_the_same_runs_one_by_one(study):
    """Runs differing in gains, controller, disturbance, payload and initial state."""
    arm = study.load_arm()
    duration = 1.5
    payload = replace(study.plant, payloads=(dp.Payload(0.5, "tool"),))
    cases = [
        dict(name="controller1"),
        dict(
            name="controller2",
            law=study.law.replace(k1=25.0),
            gains=study.gains["controller2"].replace(ka3=8.0),
        ),
        dict(plant=replace(study.plant, disturbance=study.plant.disturbance.scaled(2.0))),
        dict(start=((0.05, -0.05), (0.1, 0.0))),
        dict(plant=payload),
        dict(name="controller2", plant=payload),
    ]
    runs = [
        build(
            arm,
            study,
            c.get("name", "controller1"),
            c.get("law"),
            c.get("plant"),
            duration,
            c.get("gains"),
        )
        for c in cases
    ]
    starts = [c.get("start", (None, None)) for c in cases]
    batch = simulate_batch(
        [p for p, _ in runs],
        [c for _, c in runs],
        study.reference,
        duration,
        q0=[s[0] for s in starts],
        v0=[s[1] for s in starts],
    )
    assert len(batch) == len(runs)
    for case, start, rb in zip(cases, starts, batch, strict=True):
        p, c = build(
            arm,
            study,
            case.get("name", "controller1"),
            case.get("law"),
            case.get("plant"),
            duration,
            case.get("gains"),
        )
        q0 = None if start[0] is None else np.array(start[0])
        v0 = None if start[1] is None else np.array(start[1])
        rs = dp.simulate(p, c, study.reference, duration, q0=q0, v0=v0)
        assert rb.controller == rs.controller and rb.n == rs.n
        np.testing.assert_array_equal(rb.t, rs.t)
        for name in FIELDS:
            np.testing.assert_allclose(
                getattr(rb, name), getattr(rs, name), rtol=0, atol=1e-9, err_msg=name
            )
        np.testing.assert_array_equal(rb.saturated, rs.saturated)
    # The runs really differ from each other.
    assert np.abs(batch[0].z1 - batch[2].z1).max() > 1e-5
    assert np.abs(batch[0].z1 - batch[4].z1).max() > 1e-6


@pytest.mark.parametrize("name", ["pd", "oracle"])
def test_every_controller_kind_batches_and_equals_its_single_run(study, name):
    arm = study.load_arm()
    p1, c1 = build(arm, study, name, duration=0.5)
    p2, c2 = build(
        arm,
        study,
        name,
        plant=replace(study.plant, disturbance=study.plant.disturbance.scaled(3.0)),
        duration=0.5,
    )
    batch = simulate_batch([p1, p2], [c1, c2], study.reference, 0.5)
    for (p, c), rb in zip(
        (
            build(arm, study, name, duration=0.5),
            build(
                arm,
                study,
                name,
                plant=replace(study.plant, disturbance=study.plant.disturbance.scaled(3.0)),
                duration=0.5,
            ),
        ),
        batch,
        strict=True,
    ):
        rs = dp.simulate(p, c, study.reference, 0.5)
        for field in FIELDS:
            np.testing.assert_allclose(
                getattr(rb, field), getattr(rs, field), rtol=0, atol=1e-9, err_msg=field
            )
    assert np.abs(batch[0].z1 - batch[1].z1).max() > 1e-7


def test_record_every_keeps_every_kth_tick(study):
    arm = study.load_arm()
    (full,) = simulate_batch(*zip(build(arm, study, duration=0.5)), study.reference, 0.5)
    (sparse,) = simulate_batch(
        *zip(build(arm, study, duration=0.5)), study.reference, 0.5, record_every=10
    )
    np.testing.assert_array_equal(sparse.t, full.t[::10])
    np.testing.assert_allclose(sparse.q, full.q[::10], atol=1e-12)
    assert sparse.meta["record_every"] == 10


def test_a_diverging_run_is_cut_and_the_others_go_on(study):
    """The diverged run carries its divergence as a single run's DivergenceError does."""
    arm = study.load_arm()
    runs = [build(arm, study, duration=0.2), build(arm, study, duration=0.2)]
    ok, bad = simulate_batch(
        [p for p, _ in runs], [c for _, c in runs], study.reference, 0.2, v0=[None, (5e3, 0.0)]
    )
    assert ok.n == 400 and ok.divergence is None
    assert bad.n < ok.n and bad.divergence["quantity"] == "velocity"
    p, c = build(arm, study, duration=0.2)
    with pytest.raises(dp.DivergenceError) as err:
        dp.simulate(p, c, study.reference, 0.2, v0=np.array([5e3, 0.0]))
    assert err.value.record() == bad.divergence
    with pytest.raises(dp.DivergenceError):
        bad.raise_if_diverged()


def test_bad_batches_raise_config_error(study):
    arm = study.load_arm()
    p, c = build(arm, study, duration=0.1)
    with pytest.raises(dp.ConfigError, match="as many plants"):
        simulate_batch([], [], study.reference, 0.1)
    with pytest.raises(dp.ConfigError, match="one controller kind"):
        simulate_batch([p, p], [c, build(arm, study, "pd", duration=0.1)[1]], study.reference, 0.1)
    slow = build(arm, study, law=study.law.replace(dt=1e-3), duration=0.1)[1]
    with pytest.raises(dp.ConfigError, match="same dt"):
        simulate_batch([p, p], [c, slow], study.reference, 0.1)
    big = build(
        arm,
        study,
        gains=study.gains["controller1"].replace(actor_rbf=dp.RbfConfig(20)),
        duration=0.1,
    )[1]
    with pytest.raises(dp.ConfigError, match="RBF size"):
        simulate_batch([p, p], [c, big], study.reference, 0.1)


def test_a_one_joint_arm_batches_with_several_runs_per_payload():
    """pin.abaInParallel returns a 1-D array for nv = 1: each payload group still lands
    where it belongs (the paper's single-link rig, payloads 0, 0.5, 0.5)."""
    study = dp.paper_payload()
    arm = study.load_arm()
    plants = [
        dp.Plant(arm, replace(study.plant, payloads=(dp.Payload(m, "tip"),) if m else ()))
        for m in (0.0, 0.5, 0.5, 1.0)
    ]
    ctrls = [
        dp.make_controller("controller1", arm, study.law, study.reference, 0.3, gains=study.gains)
        for _ in plants
    ]
    batch = simulate_batch(plants, ctrls, study.reference, 0.3)
    for plant, rb in zip(plants, batch, strict=True):
        c = dp.make_controller(
            "controller1", arm, study.law, study.reference, 0.3, gains=study.gains
        )
        rs = dp.simulate(dp.Plant(arm, plant.config), c, study.reference, 0.3)
        np.testing.assert_allclose(rb.q, rs.q, atol=1e-12)
        np.testing.assert_allclose(rb.lumped_true, rs.lumped_true, atol=1e-9)
    np.testing.assert_array_equal(batch[1].q, batch[2].q)


def test_start_states_are_checked(study):
    arm = study.load_arm()
    runs = [build(arm, study, duration=0.1) for _ in range(2)]
    with pytest.raises(dp.ConfigError, match="one start"):
        simulate_batch([p for p, _ in runs], [c for _, c in runs], study.reference, 0.1, q0=[None])
