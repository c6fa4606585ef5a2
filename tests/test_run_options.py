"""simulate's options as one dataclass (SimOptions), and a run specification checked on
its arm once (RunSpec.bind) and trusted by run()."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import dobac_pin as dp
from dobac_pin.exceptions import ConfigError, NameNotFound
from dobac_pin.studies.bound import BoundSpec

DURATION = 0.05  # [s] 100 ticks at the paper's dt


@pytest.fixture(scope="module")
def paper():
    study = dp.paper_simulation()
    arm = study.load_arm()
    return study, arm


def pd_run(study, arm, *args, **kw):
    plant = dp.Plant(arm, study.plant)
    ctl = dp.make_controller("pd", arm, study.law, study.reference, DURATION, gains=study.gains)
    return dp.simulate(plant, ctl, study.reference, DURATION, *args, **kw)


def test_options_given_as_a_dataclass_or_as_keywords_are_the_same_run(paper):
    a = pd_run(*paper, dp.SimOptions(record_every=5))
    b = pd_run(*paper, record_every=5)
    assert a.n == b.n == 20
    for name in dp.sim.ARRAYS:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    over = pd_run(*paper, dp.SimOptions(record_every=5), record_every=1)  # keywords win
    assert over.n == 100


def test_an_unknown_option_and_an_unnamed_choice_are_refused(paper):
    with pytest.raises(TypeError, match="recordevery"):
        pd_run(*paper, recordevery=5)
    with pytest.raises(ConfigError, match="keep"):
        pd_run(*paper, keep="some")
    with pytest.raises(ConfigError, match="on_divergence"):
        pd_run(*paper, dp.SimOptions(on_divergence="ignore"))


def test_a_specification_is_checked_on_its_arm_when_bound(paper):
    study, arm = paper
    short = study.with_duration(DURATION).replace(controllers=("pd",))
    elsewhere = replace(short.plant, payloads=(dp.Payload(1.0, "no_such_frame"),))
    spec = short.replace(plant=elsewhere)  # made: its frame is the arm's business
    with pytest.raises(NameNotFound, match="no_such_frame"):
        spec.bind(arm)
    with pytest.raises(ConfigError, match="plant.friction.viscous"):
        short.replace(
            plant=replace(short.plant, friction=dp.Friction(viscous=(1.0, 2.0, 3.0)))
        ).bind(arm)
    bound = short.bind(arm)
    assert isinstance(bound, BoundSpec) and bound.arm is arm and bound.spec is short
    assert bound.reference.nv == arm.nv
    trusted = dp.run(bound, workers=1).results["pd"]
    checked = dp.run(short, arm=arm, workers=1).results["pd"]
    for name in dp.sim.ARRAYS:
        assert np.array_equal(getattr(trusted, name), getattr(checked, name)), name
