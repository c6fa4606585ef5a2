"""Every fixed-base arm of example-robot-data: 5 s of DOBAC with the defaults, against pd.

The table is the one ``dobac-pin robots`` lists (the candidates that load as usable
fixed-base arms); a candidate that does not load must be refused with a ModelError.
"""

import warnings

import numpy as np
import pytest

import dobac_pin as dp
from dobac_pin.model import fixed_base_candidates, load_arm
from dobac_pin.model.validate import MimicJointError
from dobac_pin.studies import defaults_for

DURATION = 5.0  # [s]


@pytest.mark.parametrize("robot", fixed_base_candidates())
def test_dobac_tracks_better_than_pd_on_every_listed_arm(robot):
    try:
        arm = load_arm(robot)
    except MimicJointError as exc:  # listed with its mimic joints locked
        arm = load_arm(robot, lock=[joint for joint, _ in exc.joints])
    except dp.ModelError as exc:  # not listed by `dobac-pin robots`; refused cleanly
        assert str(exc)
        return
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # arms that cannot hold home in limits
        settings = defaults_for(arm)
    reference = settings.build_reference(arm)
    mz = {}
    for name in ("dobac", "pd"):
        plant = dp.Plant(arm, settings.plant)
        ctrl = dp.make_controller(
            name, arm, settings.law, reference, DURATION, plant=plant, gains=settings.gains
        )
        result = dp.simulate(plant, ctrl, reference, DURATION)  # raises if it diverges
        assert np.all(np.isfinite(result.q)) and np.all(np.isfinite(result.tau))
        mz[name] = dp.tracking_indices(result, DURATION / 2)["Mz"]
    assert np.linalg.norm(mz["dobac"]) < np.linalg.norm(mz["pd"]), (robot, mz)
    assert np.all(mz["dobac"] <= mz["pd"] * 1.05), (robot, mz)
