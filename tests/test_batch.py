"""Batched rollouts equal the same runs made one by one, and fail cleanly."""

from dataclasses import replace

import numpy as np
import pytest

import dobac_pin as dp
from dobac_pin.batch import BatchRun, simulate_batch

FIELDS = ("q", "v", "tau", "e", "lumped_true", "lumped_hat", "f_hat", "xi_hat", "value",
          "wa_norm", "wc_norm")  # fmt: skip


@pytest.fixture(scope="module")
def study():
    return dp.paper_simulation()


def single(arm, study, run, duration):
    plant = dp.Plant(arm, run.plant or study.plant)
    ctrl = dp.make_controller(run.controller, arm, run.config or study.controller,
                              study.reference, duration, plant=plant)  # fmt: skip
    q0 = None if run.q0 is None else np.array(run.q0)
    v0 = None if run.v0 is None else np.array(run.v0)
    return dp.simulate(plant, ctrl, study.reference, duration, q0=q0, v0=v0)


def test_a_batch_equals_the_same_runs_one_by_one(study):
    """Runs differing in gains, controller, disturbance, payload and initial state."""
    arm = study.arm()
    runs = [
        BatchRun("controller1"),
        BatchRun("controller2", config=study.controller.replace(k1=25.0, ka3=8.0)),
        BatchRun("controller1", plant=replace(study.plant,
                                              disturbance=study.plant.disturbance.scaled(2.0))),
        BatchRun("controller1", q0=(0.05, -0.05), v0=(0.1, 0.0)),
        BatchRun("controller1", plant=replace(study.plant, payloads=(dp.Payload(0.5, "tool"),))),
        BatchRun("controller2", plant=replace(study.plant, payloads=(dp.Payload(0.5, "tool"),))),
    ]  # fmt: skip
    duration = 1.5
    batch = simulate_batch(arm, runs, study.reference, duration, config=study.controller,
                           plant=study.plant)  # fmt: skip
    assert len(batch) == len(runs)
    for run, rb in zip(runs, batch, strict=True):
        rs = single(arm, study, run, duration)
        assert rb.controller == rs.controller and rb.n == rs.n
        np.testing.assert_array_equal(rb.t, rs.t)
        for name in FIELDS:
            np.testing.assert_allclose(getattr(rb, name), getattr(rs, name), rtol=0, atol=1e-9,
                                       err_msg=name)  # fmt: skip
        np.testing.assert_array_equal(rb.saturated, rs.saturated)
    # The runs really differ from each other.
    assert np.abs(batch[0].e - batch[2].e).max() > 1e-5
    assert np.abs(batch[0].e - batch[4].e).max() > 1e-6


def test_record_every_keeps_every_kth_tick(study):
    arm = study.arm()
    full, = simulate_batch(arm, [BatchRun()], study.reference, 0.5, config=study.controller,
                           plant=study.plant)  # fmt: skip
    sparse, = simulate_batch(arm, [BatchRun()], study.reference, 0.5, config=study.controller,
                             plant=study.plant, record_every=10)  # fmt: skip
    np.testing.assert_array_equal(sparse.t, full.t[::10])
    np.testing.assert_allclose(sparse.q, full.q[::10], atol=1e-12)
    assert sparse.meta["record_every"] == 10


def test_a_diverging_run_is_cut_and_the_others_go_on(study):
    arm = study.arm()
    runs = [BatchRun(), BatchRun(v0=(5e3, 0.0))]
    ok, bad = simulate_batch(arm, runs, study.reference, 0.2, config=study.controller,
                             plant=study.plant)  # fmt: skip
    assert ok.n == 400 and "error" not in ok.meta
    assert bad.n < ok.n and "diverged" in bad.meta["error"]


@pytest.mark.parametrize("runs, message", [
    ([], "at least one run"),
    ([BatchRun("pd")], "controller1/2"),
    ([BatchRun(), BatchRun(config=dp.DobacConfig.paper_simulation().replace(dt=1e-3))], "same dt"),
    ([BatchRun(), BatchRun(config=dp.DobacConfig.paper_simulation().replace(
        actor_rbf=dp.RbfConfig(20)))], "RBF sizes"),
])  # fmt: skip
def test_bad_batches_raise_config_error(study, runs, message):
    with pytest.raises(dp.ConfigError, match=message):
        simulate_batch(study.arm(), runs, study.reference, 0.1, config=study.controller,
                       plant=study.plant)  # fmt: skip
